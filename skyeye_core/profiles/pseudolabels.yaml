# BEV pseudolabel generator (skyeye pseudolabel): every parameter, with the defaults of
# skyeye-reference.md section 7.2. Distances in metres. Unknown keys are an error.
# See docs/pseudolabels.md for what each step does.

# The window (labelled frames of the same scene from t0 - B to t0 + A) is NOT set here: it is the extract's
# windows.json, written by `skyeye extract --pseudolabel-window B,A` (default 5,30).

# depth source: pred = depth_pred/ (skyeye predict-depth), gt = depth_gt/ (evaluation only),
# geometric = ground plane from T_base_cam + stixels (no network, no GT), fused = network where it agrees
# with the geometry, geometry elsewhere (docs/pseudolabels.md "Depth sources"). `--depth` overrides it.
depth: geometric
geometric:
  raised_height_m: 0.15   # sidewalk and terrain stand this far above the road (the curb)
  contact_gap_px: 2       # unlabelled pixels allowed between a vertical run and the ground below it
  max_depth_m: 80.0       # contacts farther than this get no depth
  overhang_m: {person: 0.3, two_wheeler: 0.6}  # floating object parts (a bicycle's frame, a rider's legs) take the
                          # object's nearer contact within this reach (docs/extract_depth.md "Overhangs"; tuning town 20
                          # mIoU 56.3 -> 56.6, town 15 50.5 -> 50.5; null = off); trucks left out (town 20 truck -1.7)
fused:
  agree_rel: 0.15         # network depth within 15 % of the geometry counts as agreeing (then it is used)
  fill_vertical: false    # true: vertical pixels without a ground contact take the network depth (val: worse)
  flat_geometry: true     # road, sidewalk, terrain always take the plane (val: road 88 -> 91)
  shape_classes: null     # [car, truck]: stixel depth x the network's ratio to the run's contact (GT-shaped: car
                          # 58.4 -> 62.5 on town 20; the shipped network's shape: 41.3, so off)
  shape_max_ratio: 1.5    # the largest factor that rule puts on a stixel depth
  geometry_check_log: 0.07  # a frame whose road (network) disagrees with the extrinsics' plane by more: network depth
  recalibrate_deg: 0.5    # the drive's road (network) tilted more than this from the extrinsics' plane: the geometry
                          # uses the corrected extrinsics (report extrinsics_check; null = never)
accumulate: true          # false = t0 alone (Table 3 "no accumulation")
lift: depth               # depth | ipm (Table 3 "IPM instead of depth": flat-ground back-projection)
dynamic_mode: box         # box | cluster (no boxes) | points (no clustering, no boxes)

# lifting (per source frame)
min_depth_m: 0.1
max_depth_m: 40.0         # per-source maximum z-depth
dynamic_max_depth_m: 55.0   # person, two-wheeler, car, truck lifted up to this range (tuned on val: car +5 IoU); null = max_depth_m
pixel_stride: 1           # lift every n-th pixel in u and v
voxel_m: null             # per-frame voxel downsampling in x, z; null = the grid's BEV cell edge
voxel_y_m: null           # ... in y (down); null = 3 x voxel_m
static_column_votes: true # static classes: one point per (x, z) column and class per frame (a facade is one vote)
building_extrude_m: 0.0   # > 0: building points also vote the cells up to this far behind them along the ray
                          # (a facade hides its footprint; not in the paper); 0 = off
ipm_camera_height_m: null # null = z of T_base_cam (base_link on the ground)

# flat classes (road, sidewalk, terrain): depth = as given; ground_plane = the ray's hit on the frame's
# ground plane fitted to those points (robust to depth noise; not in the paper)
flat_depth: depth
ground_plane_range_m: 20.0  # the plane is fitted to flat points within this range

# ground/height filter for road, sidewalk, terrain
ground_filter: true
ground_tolerance_m: 0.5   # keep flat-class points within this of the local ground
ground_tile_m: 2.0        # local ground = mode of flat-point heights per tile (camera x, z)
ground_bin_m: 0.1

dynamic_window: [5, 30]   # (past, future) frames of the window whose dynamic-class points are used

# dynamic consistency with the t0 FV label
dynamic_consistency: true
depth_consistency_rel: null   # e.g. 0.1 also requires |z - D0| < 10 % of the t0 depth
free_space_check: true        # keep D0 - margin <= z <= D0 + margin + the class's max length (not in the paper)
free_space_margin_m: 0.3      # margin = free_space_margin_m + free_space_margin_rel * D0
free_space_margin_rel: 0.01
min_surface_points: 3         # with the free-space check, a cluster needs this many points on the t0 surface

# static densification
static_priority: [building, sidewalk, terrain, road]  # majority-vote tie-break and fill priority, highest first
closing_kernel_cells: 5   # 5 x 5 cells = 0.37 m at the paper grid
closing_iterations: 2
min_votes: 1
fov_mask: true            # keep only cells inside t0's horizontal field of view
level_grid: true          # grid z = viewing direction on the ground, y = gravity (odom z up), like the BEV GT

# instances (DBSCAN in 3D per class) and boxes (RANSAC ellipse, class priors)
cluster_voxel_m: 0.1      # downsampling before DBSCAN; sizes below count these voxels
cluster_in_3d: true
max_cluster_points: 10000 # per class; above it the DBSCAN voxel grows 1.5x until under (bounds the cost)
dynamic:
  person:      {eps_m: 0.3, min_samples: 5,  min_cluster_points: 8,  length_m: [0.4, 1.0], width_m: [0.4, 1.0]}
  two_wheeler: {eps_m: 0.3, min_samples: 5,  min_cluster_points: 20, length_m: [1.5, 2.2], width_m: [0.5, 1.0]}
  car:         {eps_m: 0.5, min_samples: 10, min_cluster_points: 20, length_m: [3.5, 5.5], width_m: [1.5, 2.2]}
  truck:       {eps_m: 0.5, min_samples: 10, min_cluster_points: 20, length_m: [5.0, 12.0], width_m: [2.0, 3.0]}
ransac_iterations: 200
ransac_min_points: 5
ransac_inlier_m: 0.15
ransac_seed: 0
grow_away_from_camera: true   # a box shorter than its prior grows on the side away from the camera
box_percentile: 1.0           # observed extents: the points' 1st..99th percentile (robust to stray points)

# outputs
vis_every: 25             # side-by-side picture (FV label | pseudolabel | GT) every N-th frame; 0 = none
