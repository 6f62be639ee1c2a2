"""SkyEye core: pure Python + numpy/torch/opencv/sklearn. Never imports rclpy or ROS messages."""

__version__ = "0.1.0"
