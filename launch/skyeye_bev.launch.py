"""Launch the skyeye_bev node (apt ROS 2 Jazzy; the PyPI wheels have no launch, see docs/node.md).

    ros2 launch skyeye_ros skyeye_bev.launch.py model:=/path/model.onnx \
        image:=/camera/image_raw camera_info:=/camera/camera_info
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode


def generate_launch_description():
    params_file = os.path.join(get_package_share_directory("skyeye_ros"), "msg_configs", "skyeye_bev.yaml")
    args = [
        DeclareLaunchArgument("model", description="exported SkyEye .onnx file"),
        DeclareLaunchArgument("params_file", default_value=params_file, description="node parameter file"),
        DeclareLaunchArgument("image", default_value="/camera/image_raw", description="camera image topic"),
        DeclareLaunchArgument("camera_info", default_value="/camera/camera_info", description="CameraInfo topic"),
        DeclareLaunchArgument("namespace", default_value="", description="node namespace"),
    ]
    node = LifecycleNode(
        package="skyeye_ros",
        executable="skyeye_bev_node",
        name="skyeye_bev",
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[LaunchConfiguration("params_file"), {"model": LaunchConfiguration("model")}],
        remappings=[
            ("image", LaunchConfiguration("image")),
            ("image/compressed", [LaunchConfiguration("image"), "/compressed"]),
            ("camera_info", LaunchConfiguration("camera_info")),
        ],
    )
    return LaunchDescription(args + [node])
