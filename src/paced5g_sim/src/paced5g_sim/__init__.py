"""paced5g_sim: ROS-free core modules; the nodes in ../nodes are thin rospy shells over them."""
