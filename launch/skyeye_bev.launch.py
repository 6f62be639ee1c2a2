"""Launch the skyeye_bev node (apt ROS 2 Jazzy; the PyPI wheels have no launch, see docs/node.md).

    ros2 launch skyeye_ros skyeye_bev.launch.py image:=/camera/image_raw camera_info:=/camera/camera_info
    # another model than the shipped int8 one (share/skyeye_ros/models/skyeye_lite_int8.onnx)
    ros2 launch skyeye_ros skyeye_bev.launch.py model:=/path/model.onnx

    # with the fused odom-frame map and RViz (launch/skyeye_bev.rviz, Fixed Frame odom)
    ros2 launch skyeye_ros skyeye_bev.launch.py model:=/path/model.onnx fuse:=true odom:=/odom rviz:=true
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode, Node

from launch import LaunchDescription


def generate_launch_description():
    share = get_package_share_directory("skyeye_ros")
    params_file = os.path.join(share, "msg_configs", "skyeye_bev.yaml")
    rviz_config = os.path.join(share, "launch", "skyeye_bev.rviz")
    args = [
        DeclareLaunchArgument("model", default_value="",
                              description="exported SkyEye .onnx file (empty = the shipped skyeye_lite_int8.onnx)"),
        DeclareLaunchArgument("params_file", default_value=params_file, description="node parameter file"),
        DeclareLaunchArgument("image", default_value="/camera/image_raw", description="camera image topic"),
        DeclareLaunchArgument("camera_info", default_value="/camera/camera_info", description="CameraInfo topic"),
        DeclareLaunchArgument("namespace", default_value="", description="node namespace"),
        DeclareLaunchArgument("fuse", default_value="false",
                              description="fuse with odometry: bev/fused_map + bev/fused_costmap in the odom frame"),
        DeclareLaunchArgument("odom", default_value="/odom", description="nav_msgs/Odometry topic (with fuse)"),
        DeclareLaunchArgument("rviz", default_value="false", description="also start RViz2 with launch/skyeye_bev.rviz"),
        DeclareLaunchArgument("rviz_config", default_value=rviz_config, description="RViz2 config file"),
    ]
    node = LifecycleNode(
        package="skyeye_ros",
        executable="skyeye_bev_node",
        name="skyeye_bev",
        namespace=LaunchConfiguration("namespace"),
        output="screen",
        parameters=[LaunchConfiguration("params_file"), {"model": LaunchConfiguration("model"),
                                                         "fuse": LaunchConfiguration("fuse"),
                                                         "odom_topic": LaunchConfiguration("odom")}],
        remappings=[
            ("image", LaunchConfiguration("image")),
            ("image/compressed", [LaunchConfiguration("image"), "/compressed"]),
            ("camera_info", LaunchConfiguration("camera_info")),
        ],
    )
    rviz = Node(
        package="rviz2",
        executable="rviz2",
        name="rviz2",
        arguments=["-d", LaunchConfiguration("rviz_config")],
        output="screen",
        condition=IfCondition(LaunchConfiguration("rviz")),
    )
    return LaunchDescription(args + [node, rviz])
