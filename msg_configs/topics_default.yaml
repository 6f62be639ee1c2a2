# Topic map of a SkyEye bag (DESIGN.md section 4). Copy and edit for other bag layouts;
# `skyeye info BAG --topics my_topics.yaml` shows which roles a bag provides.
# A role set to null is not used. Unknown keys are an error.
image: /camera/image_raw                       # sensor_msgs/Image rgb8 or bgr8 (the camera)
image_compressed: /camera/image_raw/compressed # sensor_msgs/CompressedImage (used when `image` is absent)
camera_info: /camera/camera_info               # sensor_msgs/CameraInfo
fv_semantic: /camera/semantic                  # sensor_msgs/Image mono8, FV class ids, 255 = ignore
odometry: /odom                                # nav_msgs/Odometry, odom -> base_link
extrinsics: /tf_static                         # tf2_msgs/TFMessage, base_link -> camera optical frame
depth_gt: /camera/depth                        # sensor_msgs/Image 32FC1 metres or 16UC1 millimetres (evaluation)
bev_gt: /bev/ground_truth                      # nav_msgs/OccupancyGrid, semantic encoding (evaluation)
base_frame: base_link                          # vehicle body frame (x forward, y left, z up)
camera_frame: camera_optical_frame             # camera optical frame (x right, y down, z forward)
