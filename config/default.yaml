%YAML:1.0
# DynaVIG configuration (dynavig::system::read_config). Every key is optional: a key left out keeps its
# default, the value written here. Unknown keys are errors. Camera intrinsics and T_BC come from the
# KITTI calibration file, not from here.

# sliding-window estimator (system/estimator.hpp)
estimator:
  # keyframes in the sliding window; >= 2
  window_size: 10
  # GNSS positions in the window (false: VIO, GNSS only initialises)
  use_gnss: true
  # static features in the window (false: INS/GNSS only)
  use_vision: true
  # IMU preintegration between keyframes (false: vision + GNSS with a constant-velocity model)
  use_imu: true
  # constant-velocity model between keyframes without an IMU (use_imu: false)
  motion_noise:
    # white-noise acceleration density q_a, m/s^2/sqrt(Hz); > 0
    accel: 1.0
    # rotation random walk density q_w, rad/sqrt(s); > 0
    gyro: 0.2
    # sigma tying the (unmeasured) biases of consecutive keyframes, rad/s and m/s^2; > 0
    bias: 0.001
  # continuous-time IMU noise densities
  imu_noise:
    # gyroscope white noise sigma_g, rad/s/sqrt(Hz); > 0
    gyro_noise: 0.00017
    # accelerometer white noise sigma_a, m/s^2/sqrt(Hz); > 0
    accel_noise: 0.002
    # gyroscope bias random walk sigma_bgw, rad/s^2/sqrt(Hz); > 0
    gyro_bias_walk: 1.9e-05
    # accelerometer bias random walk sigma_baw, m/s^3/sqrt(Hz); > 0
    accel_bias_walk: 0.003
  # gravity vector in N (ENU), m/s^2; must not be zero
  gravity: [0.0, 0.0, -9.81]
  # static feature measurement noise, px; > 0
  pixel_sigma: 1.0
  # Huber threshold of the static features, px; > 0
  huber_pixels: 2.0
  # static feature observations with a larger reprojection error after a solve are removed, px; > 0
  outlier_pixels: 5.0
  # minimum ray angle for triangulating a static point, rad; in [0, pi)
  min_parallax_rad: 0.02
  # nearest accepted triangulated depth, m; > 0
  min_depth: 1.0
  # farthest accepted triangulated depth, m (> min_depth); > 0
  max_depth: 120.0
  # LM iterations per window solve, at most; >= 1
  max_iterations: 20
  # a window solve stops when |cost change| / cost falls below this; in [0, 1]
  function_tolerance: 1e-06
  # LM's initial trust region radius (large: starts near Gauss-Newton); > 0
  initial_trust_region_radius: 1e+12
  # failed steps in a row (non-finite cost or linear solve) after which a window solve gives up; >= 1
  max_consecutive_invalid_steps: 10
  # solver threads; in [1, 256]
  num_threads: 1
  # GNSS fixes the initial heading is fitted to; >= 3
  init_fixes: 4
  # distance between the first and last initialisation fix, m (a standing start's heading waits for it); > 0
  init_min_displacement: 10.0
  # start a vehicle found standing at once, heading assumed until it drives off (needs IMU and GNSS)
  init_standing: true
  # the heading assumed at a standing start, rad from east to the body's forward axis; in [-3.141592653589793,
  # 3.141592653589793]
  init_standing_heading: 0.0
  # minimum prior standard deviation of the first state's roll and pitch, rad; > 0
  init_sigma_roll_pitch: 0.005
  # minimum prior standard deviation of the first yaw, rad; > 0
  init_sigma_yaw: 0.005
  # without an IMU: prior standard deviation of the first roll and pitch (taken as zero), rad; > 0
  init_sigma_level: 0.03
  # minimum prior standard deviation of the first velocity, m/s; > 0
  init_sigma_velocity: 0.05
  # prior standard deviation of the first gyroscope bias, rad/s; > 0
  init_sigma_gyro_bias: 0.005
  # prior standard deviation of the first accelerometer bias, m/s^2; > 0
  init_sigma_accel_bias: 0.1
  # frames kept while waiting to initialise (older ones are reported as skipped); after a standing start also
  # the outputs held while the heading is unknown; >= 1
  max_buffered_frames: 600
  # map points join the marginalisation prior once the newest yaw sigma is below this, rad (0: never); >= 0
  marginalize_points_yaw_sigma: 0.0175
  # objects in the ego's solve (true) or solved after it with the ego poses held (false)
  joint_objects: false
  # GNSS gate: a fix is taken when its innovation's chi-square (3 dof) against the fix noise plus the
  # predicted position variance is at most this (16.27: p = 0.001; 0: every fix is taken); >= 0
  gnss_gate_chi2: 16.27
  # GNSS gate: growth of the predicted position sigma with the time since the last taken fix, m/s; >= 0
  gnss_gate_drift: 0.2
  # zero-velocity update at standstill: sigma of the zero-velocity factor, m/s (0: no ZUPT); >= 0
  zupt_sigma_velocity: 0.01
  # ZUPT: largest SHOE statistic of the IMU samples between keyframes (~1 at rest under imu_noise); > 0
  zupt_imu_threshold: 3.0
  # ZUPT: largest median displacement of the static features seen by both keyframes, px; >= 0
  zupt_max_flow_px: 0.5
  # ZUPT: fewest static features seen by both keyframes for vision to vouch for the standstill; >= 1
  zupt_min_features: 20
  # non-holonomic constraint: sigma of the body's sideways velocity on every keyframe, m/s (0: off); >= 0
  nhc_sigma_lateral: 0.0
  # non-holonomic constraint: sigma of the body's vertical velocity on every keyframe, m/s (0: off); >= 0
  nhc_sigma_vertical: 0.0
  # VIO mode: the oldest keyframe's position held at its estimate to this, m (0 here or in the heading: the
  # gauge left free); >= 0
  vio_gauge_sigma_position: 0.001
  # VIO mode: the oldest keyframe's heading held at its estimate to this, rad (0 here or in the position: the
  # gauge left free); >= 0
  vio_gauge_sigma_heading: 0.0001

# vision front-end (frontend/frame.hpp)
frontend:
  # feature budget, spread over the grid (equal share per cell); >= 1
  max_features: 250
  # columns of the feature grid; >= 1
  grid_cols: 8
  # rows of the feature grid; >= 1
  grid_rows: 3
  # distance between features, px; >= 0
  min_distance: 20.0
  # Shi-Tomasi: minimum eigenvalue relative to the image's best corner; in (0, 1]
  quality_level: 0.01
  # Shi-Tomasi window side, px; in [1, 31]
  corner_block: 3
  # LK patch side, px; in [3, 201]
  lk_window: 15
  # LK pyramid levels above the image; in [0, 10]
  lk_levels: 3
  # LK iterations per level, at most; >= 1
  lk_iterations: 20
  # a level's LK iterations stop when the update is below this, px; > 0
  lk_epsilon: 0.03
  # forward-backward round trip error above which a track is dropped, px; > 0
  fb_threshold: 0.5
  # check tracks with rBRIEF descriptors
  verify_descriptors: true
  # rBRIEF distance (of 256 bits) above which a track is dropped; in [0, 256]
  max_hamming: 64
  # F-RANSAC distance to the epipolar line, px; > 0
  ransac_threshold: 1.0
  # F-RANSAC confidence; in (0, 1)
  ransac_confidence: 0.999
  # features closer to the image edge are dropped, px; >= 0
  border: 1
  # detections with a lower score are ignored; in [0, 1]
  min_score: 0.3
  # box overlap that associates a detection with an object's last box; in [0, 1]
  match_iou: 0.3
  # share of a detection's object-labelled features that decides its object; in [0, 1]
  feature_majority: 0.5
  # frames an undetected object keeps its id; >= 0
  max_missed_frames: 5
  # features within this fraction of the box size from its edge are not the object's; in [0, 0.5)
  box_shrink: 0.05
  # corners kept inside each detected box, beyond the grid budget; >= 0
  object_features: 30
  # distance between features inside boxes, px; >= 0
  object_min_distance: 8.0
  # inside boxes, corners down to this share of the image's Shi-Tomasi threshold; in (0, 1]
  object_quality: 0.25
  # features a majority needs at least; >= 1
  min_votes: 3
  # a feature in a box whose flow differs from the box's median flow by more than tolerance + relative *
  # |median flow| is background, px; >= 0
  object_flow_tolerance: 1.5
  # see object_flow_tolerance; >= 0
  object_flow_relative: 0.2
  # new keyframe: median displacement of static features since the last keyframe, px; > 0
  keyframe_parallax: 40.0
  # new keyframe: features still tracked from the last keyframe / its features, below this; in [0, 1]
  keyframe_tracked_ratio: 0.3
  # new keyframe: time since the last one, s; > 0
  keyframe_max_interval: 0.5
  # motion state: the last frames whose camera poses (the newest frame's comes after it) judge features (3
  # posed observations each) and boxes (5 over 1 s); >= 4
  motion_frames: 20
  # motion state: relative std of the static-triangulated depth sequence above which an object moves; > 0
  motion_threshold: 0.1
  # motion state: minimum ray angle, rad; in [0, pi)
  motion_min_parallax: 0.02
  # motion state: features an object needs; >= 1
  motion_min_features: 3
  # motion state from the boxes: box edge noise, px; > 0
  motion_box_sigma_px: 2.0
  # motion state from the boxes: how far the part of an object its box sees moves as the view changes, m; > 0
  motion_box_extent: 0.5
  # stage times in the front-end thread's CPU time instead of wall clock (benchmarks)
  cpu_stage_times: false

# object tracker (system/object_tracker.hpp)
objects:
  # class size priors (KITTI tracking label means); height 0 disables a class
  priors:
    car:
      # mean height, m (0: objects of this class are not tracked); >= 0
      height: 1.52
      # mean width, m; > 0
      width: 1.62
      # mean length, m; > 0
      length: 3.91
      # relative spread of the class's heights (scale prior sigma); > 0
      sigma_scale: 0.081
      # relative spread of the class's lengths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_length: 0.125
      # relative spread of the class's widths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_width: 0.085
    van:
      # mean height, m (0: objects of this class are not tracked); >= 0
      height: 2.17
      # mean width, m; > 0
      width: 1.89
      # mean length, m; > 0
      length: 4.92
      # relative spread of the class's heights (scale prior sigma); > 0
      sigma_scale: 0.165
      # relative spread of the class's lengths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_length: 0.101
      # relative spread of the class's widths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_width: 0.11
    truck:
      # mean height, m (0: objects of this class are not tracked); >= 0
      height: 3.32
      # mean width, m; > 0
      width: 2.55
      # mean length, m; > 0
      length: 9.23
      # relative spread of the class's heights (scale prior sigma); > 0
      sigma_scale: 0.121
      # relative spread of the class's lengths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_length: 0.268
      # relative spread of the class's widths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_width: 0.079
    pedestrian:
      # mean height, m (0: objects of this class are not tracked); >= 0
      height: 1.74
      # mean width, m; > 0
      width: 0.63
      # mean length, m; > 0
      length: 0.78
      # relative spread of the class's heights (scale prior sigma); > 0
      sigma_scale: 0.084
      # relative spread of the class's lengths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_length: 0.303
      # relative spread of the class's widths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_width: 0.203
    cyclist:
      # mean height, m (0: objects of this class are not tracked); >= 0
      height: 1.74
      # mean width, m; > 0
      width: 0.6
      # mean length, m; > 0
      length: 1.74
      # relative spread of the class's heights (scale prior sigma); > 0
      sigma_scale: 0.068
      # relative spread of the class's lengths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_length: 0.09
      # relative spread of the class's widths at a given height (box factor's shape spread; 0: none); >= 0
      sigma_width: 0.242
  # motion model: dynamics (velocity in N, Sigma = sigma_velocity^2 exp(|v| k_O)), constant_velocity (fixed
  # Sigma = sigma_velocity^2), ctrv (constant turn rate, velocity in O)
  model: dynamics
  # object feature noise on the normalised plane (1 px at KITTI's 721.5377 px focal length); > 0
  feature_sigma: 0.0013859289680913417
  # Huber threshold of the object features, whitened units; > 0
  huber: 2.0
  # box edge noise on the normalised plane (2 px at 721.5377 px); > 0
  box_sigma: 0.0027718579361826834
  # constant-velocity step over one keyframe interval: position deviation from the prediction, m; > 0
  sigma_position: 0.05
  # the same step's yaw deviation, rad; > 0
  sigma_yaw: 0.01
  # velocity change per keyframe at standstill [v_psi rad/s, v m/s x 3]; each > 0
  sigma_velocity: [0.05, 0.5, 0.5, 0.05]
  # dynamics model growth of sigma_velocity with speed, per m/s; each >= 0
  k_O: [0.15, 0.1, 0.1, 0.0]
  # velocity across the object's heading (slip, heading against chord), m/s; > 0
  sigma_lateral_velocity: 1.5
  # moving objects' kinematic and dynamics factors divided by the scale on their translational rows (without
  # it the motion factors shrink a monocular object's scale; false: the paper's factors)
  scale_normalised_motion: true
  # a static object's position step, m; > 0
  static_sigma_position: 0.01
  # a static object's yaw step, rad; > 0
  static_sigma_yaw: 0.002
  # shape prior on each object point in O, m; > 0
  point_prior_sigma: 1.5
  # gauge prior on the first state's position until the first marginalisation, m; > 0
  gauge_sigma_position: 2.0
  # gauge prior on the first state's yaw, rad; > 0
  gauge_sigma_yaw: 0.3
  # consecutive keyframes with a box before an object is initialised; >= 2
  init_views: 3
  # speed below which an object counts as still, m/s; >= 0
  still_speed: 0.7
  # keyframes without an observation before an object is dropped; >= 0
  max_missed: 3
  # still keyframes before an object becomes static; >= 1
  static_confirm: 3
  # motion state classifier (object/motion_state.hpp)
  motion_state:
    # static when the median relative depth spread is below this; > 0
    threshold: 0.05
    # angle between the two rays of a pair, rad; in [0, pi)
    min_parallax: 0.02
    # depth in both cameras of a pair, m; > 0
    min_depth: 0.5
    # valid pairs per feature (a spread needs two depths); >= 2
    min_pairs: 2
    # features an object needs; >= 1
    min_features: 3
  # camera travel over the window below which the scale is held (unobservable), m; >= 0
  min_baseline: 1.0
  # the heading is re-set once from the estimated velocity when it is this fast over align_states states, m/s;
  # >= 0
  align_speed: 2.0
  # states the speed must stay above align_speed for that; >= 1
  align_states: 5
  # a static object whose box is off by more than this many sigmas in revive_keyframes keyframes in a row
  # moves again; > 0
  revive_gate: 5.0
  # keyframes in a row for revive_gate; >= 1
  revive_keyframes: 2
  # a static object's pose re-fitted after each solve to its boxes since its confirmation and the window's
  # information then, at the confirmation's scale (false: held as confirmed)
  refine_static: true
  # newest boxes of a static object kept for refine_static; >= 1
  static_max_views: 30
  # moving objects' box bottoms on the road the ego has driven (object/ground_factor.hpp), and static objects'
  # in refine_static
  ground_contact: true
  # the camera's pitch error against the road, rad: the ground contact's deviation grows by it times the
  # range; >= 0
  ground_sigma_pitch: 0.01
  # the road under objects, from the ego's keyframes (object/road_surface.hpp)
  road:
    # body (IMU) origin above the road, m (KITTI: 0.93); >= 0
    body_height: 0.93
    # road roughness and ego height error, m; > 0
    sigma_height: 0.05
    # the body's tilt against the road (suspension, crossfall), rad: grows the deviation with distance; >= 0
    sigma_attitude: 0.01
    # the road grade's change per metre, 1/m (0.0015: roads designed for 50 km/h); >= 0
    curvature: 0.0015
    # no road height farther than this from every ego sample, m; > 0
    max_distance: 60.0
    # ego keyframes kept as road samples; >= 1
    max_samples: 400
