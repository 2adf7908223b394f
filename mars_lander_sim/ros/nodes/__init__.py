"""ROS 2 nodes of the simulation (the only place in mars_lander_sim that imports rclpy)."""
