# Parameters of the skyeye_bev node, every one with its default (skyeye_ros/node/params.py).
#   skyeye_bev_node --ros-args --params-file msg_configs/skyeye_bev.yaml -p model:=/path/to/model.onnx
# Values are read once in on_configure (deactivate -> cleanup -> configure -> activate to apply changes).
skyeye_bev:
  ros__parameters:
    model: ""                        # exported SkyEye .onnx; its metadata sets grid, classes, input size; "" = shipped int8
    autostart: true                  # configure + activate at start-up
    image_transport: raw             # raw: sensor_msgs/Image on 'image'; compressed: CompressedImage on 'image/compressed'
    intrinsics_source: camera_info   # camera_info | parameters (fx, fy, cx, cy below)
    fx: 0.0                          # pixels of the incoming image (intrinsics_source: parameters)
    fy: 0.0
    cx: 0.0
    cy: 0.0
    rectified: false                 # true: 'image' is rectified, use CameraInfo P; false: use K
    info_sync: exact                 # exact: CameraInfo with the image's stamp; latest: else the newest of that size
    info_wait_s: 0.1                 # how long to wait for the image's CameraInfo, seconds
    grid_frame: ""                   # "": the image's optical frame, grid on the ground; or a body frame (base_link)
    camera_to_grid_frame_xyz: [0.0, 0.0, 0.0]                    # camera optical frame in grid_frame, metres
    camera_to_grid_frame_rpy: [-1.5707963267948966, 0.0, -1.5707963267948966]  # radians (level camera along +x)
    level_camera: true               # pitch/roll in the rpy above: level the images (K R K^-1) and the grid before the model
    camera_height: 0.0               # metres above the ground; 0 = the model metadata's camera_height_m
    class_costs: [0, 50, 100, 60, 100, 100, 100, 100]  # 0..100 per class: road sidewalk building terrain person two_wheeler car truck
    confidence_threshold: 0.0        # cells below this confidence are published as unknown (-1)
    publish_color: true              # rgb8 picture on bev/color
    num_threads: 0                   # onnxruntime intra-op threads (0 = its default)
    prefer_gpu: true                 # CUDA execution provider when available
    diagnostics_period_s: 1.0        # /diagnostics period, seconds
    fuse: false                      # fuse frames with odometry: bev/fused_map + bev/fused_costmap in the odom frame
    odom_topic: /odom                # nav_msgs/Odometry (odom -> base_link); camera pose in base_link = camera_to_grid_frame_xyz/rpy
    odom_frame: odom                 # expected Odometry header.frame_id ("" accepts any)
    odom_max_gap_s: 0.25             # interpolate only between odometry samples at most this far apart (never extrapolate)
    odom_wait_s: 0.05                # wait this long for odometry newer than the image stamp
    odom_max_jump_m: 5.0             # an odometry step longer than this resets the fused map
    fusion_config: ""                # FusionConfig YAML (size_m, centre_ahead_m, decay_static, decay_dynamic, min_confidence); "" = defaults
    # QoS overrides (ROS 2 standard), e.g. for a reliable-only camera driver:
    # qos_overrides./camera/image_raw.subscription.reliability: reliable
