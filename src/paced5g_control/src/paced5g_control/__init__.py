"""paced5g_control: ROS-free core modules; the nodes in ../nodes are thin rospy shells over them."""
