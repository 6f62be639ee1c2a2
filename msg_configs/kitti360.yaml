# Topic map of bags written by `skyeye kitti360-to-bag` (docs/kitti360.md). The converter writes these
# topics and `skyeye extract BAG --topics msg_configs/kitti360.yaml` reads them back; the defaults of
# topics_default.yaml are the same names, so extract also works without --topics.
# KITTI-360 label ids -> FV classes: skyeye_core/datasets/kitti360.py (the one table).
image: /camera/image_raw                       # sensor_msgs/Image rgb8: rectified image_00 (data_rect)
image_compressed: /camera/image_raw/compressed # sensor_msgs/CompressedImage jpeg (with --compressed)
camera_info: /camera/camera_info               # P_rect_00 scaled to --size; rectified, no distortion
fv_semantic: /camera/semantic                  # mono8 FV ids from data_2d_semantics (labelled frames only)
odometry: /odom                                # nav_msgs/Odometry odom -> base_link from poses.txt
extrinsics: /tf_static                         # base_link -> camera_optical_frame (calib_cam_to_pose + R_rect_00)
depth_gt: null                                 # KITTI-360 has no dense depth images
bev_gt: /bev/ground_truth                      # with --bev-gt: the KITTI-360 BEV release masks (paper grid)
base_frame: base_link                          # x forward, y left, z up, on the road below the pose frame
camera_frame: camera_optical_frame             # rectified camera 00 optical frame (x right, y down, z forward)
