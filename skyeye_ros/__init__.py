"""Everything of SkyEye that speaks ROS formats (rclpy only inside skyeye_ros.node)."""
