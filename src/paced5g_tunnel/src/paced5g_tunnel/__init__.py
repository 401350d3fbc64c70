"""paced5g_tunnel: ROS-free core modules; the nodes in ../nodes are thin rospy shells over them."""
