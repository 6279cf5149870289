# reefmesh default configuration: every option with its default. Each section maps one to
# one onto a stage's Options struct; keys left out of a file keep these defaults and an
# unknown key is an error. Override one key on the command line with
#   --set section.key=value     e.g. --set enhance.clahe.clip_limit=0.02
# `reefmesh config [--config FILE] [--set ...]` prints the effective configuration.

# Contrast enhancement of the images features are detected on.
enhance:
  # Enhancement method: none, he (global histogram equalisation), stretch, clahe.
  method: clahe
  # Marine-snow suppression, applied first (to the lightness of colour images) when on: small
  # bright blobs are masked and filled from their surroundings.
  snow:
    # off, on, or auto (only pairs with few valid points, see auto_max_point_fraction).
    mode: auto
    # auto: a pair whose valid points are fewer than this fraction of its left keypoints is
    # reconstructed again with snow suppressed, and the result with more valid points is kept.
    auto_max_point_fraction: 0.05
    # Largest blob radius treated as snow (the top-hat's disc), pixels (>= 1).
    radius_px: 6
    # Smallest brightness of a blob above its surroundings, fraction of the full range (> 0).
    min_contrast: 0.06
    # Extra Gaussian smoothing of the image the mask is found on (after denoise_sigma_px), pixels;
    # 1.5 on top of the denoising dropped faint snow and lost tracking 10 times on the turbid dive.
    blur_sigma_px: 0
    # The mask is grown by this many pixels to cover each blob's halo (>= 0).
    dilate_px: 2
    # The whole image is also smoothed by a Gaussian of this sigma, pixels (0: not): in dim, snowy
    # water sensor noise swamps the fine texture (the turbid dive lost tracking 11 times without
    # it, 3 times with it; docs/map.md).
    denoise_sigma_px: 1.5
  # CLAHE parameters (used when method is clahe).
  clahe:
    # Target distribution of each tile's histogram (MATLAB 'Distribution').
    distribution: uniform
    # Shape parameter of the exponential and Rayleigh distributions, > 0 (MATLAB 'Alpha').
    alpha: 0.4
    # Contrast limit in [0, 1]; 1 is plain adaptive equalisation (MATLAB 'ClipLimit').
    clip_limit: 0.01
    # Tile grid as [rows, cols], each >= 2 (MATLAB 'NumTiles'; cv::Size(cols, rows)).
    num_tiles: [8, 8]
    # Histogram bins, 2 to 65536 (MATLAB 'NBins').
    nbins: 256
    # Output range: full range of the type, or the input's own [min, max] (MATLAB 'Range').
    range: full
  # Contrast stretch parameters (used when method is stretch).
  stretch:
    # Share of pixels saturated at the dark end, in percent (stretchlim's default 1%).
    low_percent: 1
    # Share of pixels saturated at the bright end, in percent (stretchlim's default 1%).
    high_percent: 1

# Keypoint detector and descriptor.
features:
  # Detector and descriptor: sift (the paper), orb, akaze, brisk.
  type: sift
  # SIFT parameters (used when type is sift).
  sift:
    # Keep at most this many keypoints, the strongest by response; 0 keeps all.
    max_features: 0
    # Scale levels per octave (Lowe uses 3).
    octave_layers: 3
    # Minimum DoG contrast; larger values give fewer, stronger keypoints (> 0).
    contrast_threshold: 0.04
    # Maximum principal-curvature ratio; edge-like responses above it are dropped (> 0).
    edge_threshold: 10
    # Gaussian blur of the first octave's base image (> 0).
    sigma: 1.6
    # Build the first octave on a 2x upsampled image (Lowe, cv::SIFT); false starts at the input
    # resolution: about 4x less detection work, about half the keypoints.
    upsample: true
    # ...but only for detection images of at most this many megapixels (0: any size). Small images
    # need the 2x octave's fine keypoints; 720p and larger have enough at their own resolution, and
    # there it quadruples detection time (docs/pair.md, "Session 15").
    upsample_max_mpx: 0.4
    # Detect on the image scaled by 1/downscale (>= 1) and map keypoints back to full-resolution
    # coordinates: the speed knob (SIFT time scales with the pixel count).
    downscale: 1
    # Haze and low light: an image giving fewer keypoints than this per megapixel (of the input
    # image) is detected again with contrast_threshold * low_contrast_factor; 0 never retries.
    min_keypoints_per_mpx: 2000
    # Factor on contrast_threshold for that second detection, in (0, 1].
    low_contrast_factor: 0.25
  # ORB parameters (used when type is orb).
  orb:
    # Keep at most this many keypoints (> 0).
    max_features: 5000
    # Pyramid decimation ratio between levels (> 1).
    scale_factor: 1.2
    # Pyramid levels (>= 1).
    levels: 8
    # Border in pixels where no keypoints are detected; should match patch_size (>= 0).
    edge_threshold: 31
    # Pyramid level that holds the input image (>= 0).
    first_level: 0
    # Keypoint ranking score.
    score: harris
    # Size of the patch the oriented BRIEF descriptor samples (>= 2).
    patch_size: 31
    # FAST detector threshold (>= 0).
    fast_threshold: 20
  # AKAZE parameters (used when type is akaze).
  akaze:
    # Descriptor kind.
    descriptor: mldb
    # MLDB descriptor length in bits, 0 = full length (486 bits); ignored for KAZE (>= 0).
    descriptor_size: 0
    # MLDB channels: 1 intensity, 2 + gradient x, 3 + gradient y (1 to 3).
    descriptor_channels: 3
    # Detector response threshold (> 0).
    threshold: 0.001
    # Maximum octave evolution (>= 1).
    octaves: 4
    # Sublevels per octave (>= 1).
    octave_layers: 4
    # Diffusion conductance function.
    diffusivity: pm_g2
  # BRISK parameters (used when type is brisk).
  brisk:
    # AGAST detection threshold (>= 0).
    threshold: 30
    # Detection octaves, 0 = single scale (>= 0).
    octaves: 3
    # Scale of the sampling pattern around a keypoint (> 0).
    pattern_scale: 1

# Descriptor matching.
match:
  # Nearest-neighbour search: brute_force (exact) or flann (approximate, faster on many features).
  matcher: brute_force
  # Lowe's ratio test: keep a match only if best < ratio * second-best distance.
  ratio_test: true
  # Ratio of the ratio test, in (0, 1]; smaller is stricter.
  ratio: 0.8
  # Mutual check: keep left i -> right j only if j's nearest left neighbour is i.
  cross_check: true
  # FLANN k-d forest size for float descriptors (>= 1).
  flann_trees: 4
  # FLANN leaves visited per query; more is more exact and slower (>= 1).
  flann_checks: 64
  # FLANN LSH hash tables for binary descriptors (>= 1).
  lsh_tables: 6
  # FLANN LSH hash key length in bits (1 to 32).
  lsh_key_size: 12
  # FLANN LSH multi-probe level; 0 is plain LSH (>= 0).
  lsh_multi_probe: 1
  # With a calibration, compare each left keypoint only with the right keypoints near its
  # rectified epipolar line and inside the disparity range (filters.*_disparity_px); the ratio
  # test and mutual check then run among those candidates (brute force; matcher is not used).
  epipolar_guided: true
  # Half height of that band around the epipolar line, rectified pixels (> 0). 3 rather than 2
  # lets the vertical alignment correct a calibration up to 3 px off (docs/pair.md).
  guided_band_px: 3

# The paper's rule: drop matches whose distance exceeds the mean.
outlier_rule:
  # Which distance the mean rule uses: off, descriptor (DMatch distance), pixel (displacement).
  distance: descriptor

# Geometric filters (calibrated) or fundamental-matrix RANSAC (uncalibrated).
filters:
  # Distance to the epipolar line: |y_left - y_right| in rectified pixels.
  use_epipolar: true
  max_epipolar_distance_px: 1
  # Disparity x_left - x_right in rectified pixels.
  use_disparity_range: true
  min_disparity_px: 0
  max_disparity_px: 1000
  # Linear triangulation in front of both cameras.
  use_positive_depth: true
  # Depth (z in the left camera) of the linear triangulation, metres.
  use_depth_range: true
  min_depth_m: 0.1
  max_depth_m: 30
  # Reprojection error of the linear triangulation, the worse of both views, original pixels.
  use_reprojection: true
  max_reprojection_error_px: 2
  # Uncalibrated pairs: RANSAC on the fundamental matrix; distance to the epipolar line (pixels),
  # confidence and iteration limit.
  fundamental_threshold_px: 1
  fundamental_confidence: 0.999
  fundamental_max_iterations: 2000
  # Least-squares refits of F on the inliers after RANSAC, each followed by re-classification.
  fundamental_refits: 2
  # Sub-pixel disparity refinement (needs the rectified pair).
  subpixel:
    # Refine matches (needs the rectified pair).
    enabled: true
    # Refine on the enhanced images the features were found on instead of the grey originals.
    # Off: CLAHE maps the two views differently, which biased the sample dive's depths by +6 mm.
    on_enhanced: false
    # Final sub-pixel step after the ZNCC search.
    method: lucas_kanade
    # Sampling between pixels: cubic_bspline (the cubic B-spline through the pixels) or
    # cubic_convolution (Keys' a = -0.5), which smooths a window more at half-pixel shifts and so
    # pulls the disparity by up to 0.04 px with its sub-pixel fraction (Venus median 0.58 %
    # against 0.53 %).
    interpolation: cubic_bspline
    # Half size of the square matching window, pixels (window 2r+1).
    window_radius_px: 5
    # Whole-pixel disparity shifts searched either side of the matched disparity.
    search_radius_px: 2
    # Lowest accepted ZNCC at the refined disparity, in [-1, 1].
    min_zncc: 0.8
    # Lowest grey-level standard deviation of the left window.
    min_window_stddev: 1
    # Lucas-Kanade iteration limit and convergence step, pixels.
    max_iterations: 20
    step_tolerance_px: 0.0001
    # Lucas-Kanade also estimates a vertical offset of the right window (residual rectification
    # error), up to max_vertical_offset_px before the fit counts as diverged. Off by default: on
    # the Middlebury pairs it made the depth error worse.
    estimate_vertical_offset: false
    max_vertical_offset_px: 1
    # Depth-edge check: the ZNCC peak of a small centred window (radius in pixels) must lie within
    # max_center_disagreement_px of the refined disparity, else the match straddles a depth edge.
    check_center_window: true
    center_window_radius_px: 2
    max_center_disagreement_px: 0.5
    # The small window judges only where its own best ZNCC reaches this, in [-1, 1]: in noise or
    # haze a 5x5 window's peak wanders and would reject good matches (-1: always judges).
    center_window_min_zncc: 0.8
    # affine_lucas_kanade: largest |disparity change per pixel| before the fit counts as diverged.
    max_disparity_gradient: 0.5
  # Last stage: a match must be supported by its neighbours in the left image, i.e. enough of
  # its nearest kept matches obey the disparity-gradient limit with it (a lone wrong match
  # jumps in disparity; a surface, even a steep one, does not).
  use_neighbours: true
  # How many nearest kept matches (rectified left positions) are asked (>= 1).
  neighbour_count: 8
  # Of those, how many must agree; fewer neighbours than this means all must agree (>= 1).
  min_neighbour_support: 4
  # Disparity-gradient limit |d_i - d_j| / |p_i - p_j| of agreeing neighbours (> 0).
  max_disparity_gradient: 0.3

# Match propagation (calibrated pairs with sub-pixel refinement): corners of the rectified left
# image between the filtered matches take the disparity their nearest matches agree on and are
# located in the right image by the sub-pixel stage's ZNCC search and refinement. In haze it
# adds the points descriptors cannot match (docs/pair.md). `reefmesh run` leaves them out of
# registration (no descriptor) and fuses them with the dense points.
propagation:
  # Add propagated corner matches.
  enabled: true
  # Find the corners on the enhanced left image the features were found on, instead of the
  # image filters.subpixel refines on: in haze it has many more.
  on_enhanced: true
  # Match them (and run the semi-global prior) on the enhanced pair too, instead of the images
  # filters.subpixel refines on (CLAHE maps the two views differently).
  match_on_enhanced: false
  # Most corners taken from the rectified left image (strongest first).
  max_corners: 6000
  # Corner quality relative to the strongest corner (cv::goodFeaturesToTrack qualityLevel).
  corner_quality: 0.01
  # Least distance between corners, and from a corner to a match, pixels.
  min_distance_px: 4
  # Nearest matches that predict a corner's disparity (>= 3).
  seed_count: 6
  # Farthest match used, pixels.
  max_seed_distance_px: 40
  # Largest residual of those matches from the disparity plane fitted to them, pixels; more (a
  # depth edge, a wrong match): the corner is skipped.
  max_seed_residual_px: 0.5
  # Steepest disparity plane accepted, |disparity change per pixel| along x and y: steeper is a
  # depth edge between the matches, not a floor.
  max_disparity_gradient: 0.3
  # Whole-pixel search either side of the predicted disparity (>= 1).
  search_radius_px: 2
  # Growing rounds: corners matched in one round predict others in the next (>= 1).
  rounds: 3
  # Lowest ZNCC at the refined disparity, in [-1, 1]: stricter than filters.subpixel.min_zncc,
  # since no descriptor vouches for the match.
  min_zncc: 0.9
  # Largest distance of the refined disparity from the prediction, pixels.
  max_prediction_error_px: 0.5
  # Left-right check: the right point refined back against the left image must land within this
  # of the left point, pixels (< 0: no check).
  max_left_right_difference_px: 0.5
  # Shear the right window by the predicted disparity's slope: on a floor seen obliquely the
  # disparity changes by a few pixels over a window, and an unsheared window no longer correlates.
  shear_windows: true
  # Corners no plane of nearby matches predicts take the disparity of semi-global matching
  # (cv::StereoSGBM) of the rectified pair instead: matches are sparse where descriptors fail.
  sgbm_prior: true
  # The semi-global matching runs at most this wide, pixels (the pair is scaled down to it).
  sgbm_max_width_px: 640
  # The matches' 2nd-98th percentile disparities widened by this fraction either way: the range
  # the semi-global matching searches and the uniqueness check scans.
  disparity_range_margin: 0.3
  # Largest distance of the refined disparity from the semi-global one, pixels.
  sgbm_max_prediction_error_px: 1
  # The semi-global disparities over the refinement window must all be matched and lie within
  # this of the plane through them, pixels of the matching resolution: a depth edge or an
  # occlusion fails.
  sgbm_max_plane_residual_px: 0.5
  # Semi-global matching's blocks carry a foreground's disparity a few pixels onto the
  # background beside it, where the window's plane still fits: its matched disparities this many
  # pixels (of the matching resolution) around the window must also lie within
  # sgbm_edge_max_residual_px of the plane (unmatched ones there are flat texture, allowed).
  sgbm_edge_margin_px: 2
  sgbm_edge_max_residual_px: 2
  # A match the semi-global prior predicted must correlate better than at every other whole
  # disparity of that range (beyond search_radius_px) by this much ZNCC: on a repeated pattern
  # semi-global matching can settle one period off (< 0: no check).
  min_uniqueness_margin: 0.05

# Stereo rectification and point undistortion.
plane_smoothing:
  # Average the refined disparities of points on locally flat patches with their neighbours'
  # plane (calibrated pairs with filters.subpixel); rough patches and depth edges keep their own.
  enabled: true
  # Neighbours are the other points within this distance in the rectified left image, pixels.
  radius_px: 20
  # Fewest neighbours (after dropping outliers) that make a plane.
  min_neighbours: 8
  # Neighbours farther from their plane than this many robust standard deviations are dropped
  # and the plane fitted again.
  outlier_sigmas: 3
  # Largest RMS residual of the kept neighbours about their plane, pixels: rougher is relief.
  max_plane_rms_px: 0.05
  # A point farther from its neighbours' plane than this many of their RMS residuals keeps its
  # disparity (another surface, or wrong).
  max_deviation_sigmas: 3
  # The residual scale above is at least this, pixels.
  min_sigma_px: 0.02
rectification:
  # cv::stereoRectify free scaling: 0 keeps only valid pixels, 1 keeps every source pixel, -1 is
  # OpenCV's default (no scaling).
  alpha: -1
  # Iteration limit of the iterative point undistortion; OpenCV's default of 5 is too few for
  # strong lens distortion.
  undistort_max_iterations: 100
  # Stop the undistortion iterations when the reprojected point is this close (pixels).
  undistort_tolerance_px: 1e-10
  # The sub-pixel stage's rectified images extend this far beyond the rectified frame on every
  # side, pixels (>= 0): at large disparities a right point often lies outside the frame though
  # the camera saw it, and the match would be dropped. 64 gave the real FLSea pair 30 % more
  # points but made the turbid dive's map drift 5.4 % (docs/pair.md): off by default.
  refine_margin_px: 0
  # Per-pair correction of the residual vertical misalignment a slightly-off calibration leaves
  # (true matches a fraction of a pixel off each other's row; 0.6 px halves the refined points):
  # a robust plane through the matches' row differences, removed by resampling the right image.
  vertical_alignment:
    # Fit the misalignment to the matches and resample the right image to remove it.
    enabled: true
    # Fewer matches than this within max_offset_px of their row: no correction.
    min_matches: 30
    # Matches farther than this from their row (rectified pixels) are left out of the fit.
    max_offset_px: 4
    # Correct only when the fitted offset reaches this (pixels) somewhere among the matches...
    min_correction_px: 0.15
    # ...and this multiple of the keypoint rows' own scatter about the fit (robust standard
    # deviation): on hazy and turbid pairs with an exact calibration the rows scattered 0.55-0.9
    # px and their fit wandered up to 1 px.
    min_offset_to_scatter: 1.5
    # Matches departing from the fit by more than this many robust standard deviations are
    # left out of the next fit.
    outlier_sigmas: 3
    # Robust refits after the first least-squares fit.
    refits: 5
    # A slope along x or y is fitted only when the matches spread at least this far along it
    # (standard deviation, pixels).
    min_spread_px: 20

# Triangulation and per-point acceptance.
triangulate:
  # Refine the linear solution by Gauss-Newton on the reprojection errors of both views.
  refine: true
  # Gauss-Newton iteration limit, >= 1.
  max_iterations: 10
  # Gauss-Newton stops when a step moves the point by less than this fraction of its depth.
  relative_step_tolerance: 1e-12
  # Largest accepted depth (z in the left camera), metres.
  max_depth_m: 50
  # Smallest accepted angle between the two viewing rays at the point, degrees.
  min_parallax_deg: 0.1
  # Largest accepted reprojection error (the worse of the two views), original pixels.
  max_reprojection_error_px: 2

# 2.5D Delaunay surface.
mesh:
  # Drop a triangle whose longest 3D edge exceeds this, metres; 0 disables.
  max_edge_m: 0
  # Drop a triangle whose longest 3D edge exceeds this fraction of its mean vertex depth; 0
  # disables.
  max_edge_relative_to_depth: 0.1
  # Drop a triangle whose normal makes more than this angle with the ray from the left camera to
  # its centroid, degrees in (0, 90]; 90 disables (degenerate triangles are still dropped).
  max_view_angle_deg: 80

# Video decoding.
video:
  # FFmpeg decoder threads per stream (1 to 16; bounded because the machines have 2 cores).
  decode_threads: 1

# Synchronisation of the right camera to the left.
sync:
  # auto: audio when both videos have audio (visual when its confidence is too low), else visual.
  method: auto
  # Search range in frames, either way (>= 0).
  max_offset_frames: 60
  # Rate the audio is analysed at, Hz (1000 to 192000). Reef sound (snapping shrimp, clicks) is
  # broadband and mostly above 4 kHz, while the rumble below differs between housings: 24 kHz
  # keeps the band up to 12 kHz (docs/sync.md: 8 kHz lost the synthetic dives' clicks).
  audio_sample_rate: 24000
  # Length of each measurement window, seconds (> 0).
  window_s: 20
  # Distance between window starts, seconds (> 0); drift is followed from window to window.
  window_step_s: 60
  # Offset used by method fixed (CLI --offset N).
  fixed_offset_frames: 0
  # Gaussian sigmas (seconds, each >= 0, at least one) smoothing the GCC-PHAT correlation before
  # peak picking; each window keeps the most confident. Clock drift smears the peak within a
  # window (1 frame per 2 min over 20 s: 5.5 ms) and smoothing gathers it, but it flattens the
  # sharp peak of a steady clock below the noise: 0 (none) keeps that one.
  audio_peak_smoothing_s: [0, 0.003]
  # Windows whose confidence is below this are dropped (the best one is always kept), in [0, 1].
  min_window_confidence: 0.2
  # auto falls back from audio to visual when the audio confidence is below this, in [0, 1].
  min_audio_confidence: 0.3
  # Visual method settings.
  visual:
    # Left frames sampled per window, spread evenly over it (>= 1).
    frames_per_window: 5
    # Distance between consecutive sampled frames (>= 1); close samples share right frames, so a
    # window decodes features of frames_per_window * spacing + 2 * max_offset_frames frames.
    sample_spacing_frames: 3
    # At most this many windows are measured (>= 1): each needs many feature detections.
    max_windows: 3
    # A match agrees with the epipolar geometry when its rectified rows differ by less (pixels of
    # the full-resolution rectified images, > 0).
    max_row_error_px: 1
    features: {'akaze': {'descriptor': 'mldb', 'descriptor_channels': 3, 'descriptor_size': 0, 'diffusivity': 'pm_g2', 'octave_layers': 4, 'octaves': 4, 'threshold': 0.001}, 'brisk': {'octaves': 3, 'pattern_scale': 1, 'threshold': 30}, 'orb': {'edge_threshold': 31, 'fast_threshold': 20, 'first_level': 0, 'levels': 8, 'max_features': 5000, 'patch_size': 31, 'scale_factor': 1.2, 'score': 'harris'}, 'sift': {'contrast_threshold': 0.04, 'downscale': 2, 'edge_threshold': 10, 'max_features': 1000, 'octave_layers': 3, 'sigma': 1.6, 'upsample': true, 'upsample_max_mpx': 0.4, 'min_keypoints_per_mpx': 0, 'low_contrast_factor': 0.25}, 'type': 'sift'}
    # Descriptor matching.
    match:
      # Nearest-neighbour search: brute_force (exact) or flann (approximate, faster on many
      # features).
      matcher: brute_force
      # Lowe's ratio test: keep a match only if best < ratio * second-best distance.
      ratio_test: true
      # Ratio of the ratio test, in (0, 1]; smaller is stricter.
      ratio: 0.8
      # Mutual check: keep left i -> right j only if j's nearest left neighbour is i.
      cross_check: false
      # FLANN k-d forest size for float descriptors (>= 1).
      flann_trees: 4
      # FLANN leaves visited per query; more is more exact and slower (>= 1).
      flann_checks: 64
      # FLANN LSH hash tables for binary descriptors (>= 1).
      lsh_tables: 6
      # FLANN LSH hash key length in bits (1 to 32).
      lsh_key_size: 12
      # FLANN LSH multi-probe level; 0 is plain LSH (>= 0).
      lsh_multi_probe: 1
      # With a calibration, compare each left keypoint only with the right keypoints near its
      # rectified epipolar line and inside the disparity range (filters.*_disparity_px); the ratio
      # test and mutual check then run among those candidates (brute force; matcher is not used).
      epipolar_guided: true
      # Half height of that band around the epipolar line, rectified pixels (> 0).
      guided_band_px: 3

# Stereo pair selection by sharpness and overlap.
select:
  # Frames are downscaled to this width (pixels) for scoring and tracking.
  analysis_width_px: 320
  # Select a new pair when the overlap with the last selected one drops to this fraction.
  target_overlap: 0.7
  # Candidates are gathered while the overlap is within target_overlap +- this margin.
  window_overlap_margin: 0.1
  # Bound on the candidate window in frames (the caller buffers this many frames).
  max_window_frames: 30
  # A frame is blurred when its sharpness is below this fraction of the running level.
  blur_ratio: 0.5
  # Time constant (seconds) of the running sharpness level; slow enough to ignore blur stretches,
  # fast enough to follow turbidity.
  running_level_s: 3
  # Fraction of the normal running-level update that a blurred frame applies (so a long blur
  # stretch pulls the level down only slowly, yet a lasting drop is followed eventually).
  blurred_level_weight: 0.1
  # Mean grey (0-255) of either camera below this: black frame.
  black_level: 10
  # Mean absolute grey difference to the previous frame, in either camera, below this: frozen.
  frozen_diff: 0.5
  # Aperture of the Laplacian used for sharpness (1 is the 3x3 four-neighbour kernel; 1|3|5|7).
  laplacian_ksize: 1
  # Motion model fitted to the tracked corners.
  motion_model: similarity
  # Corners seeded on each selected left image for tracking.
  max_track_points: 300
  # Corner quality relative to the strongest corner (goodFeaturesToTrack qualityLevel).
  corner_quality: 0.01
  # Minimum distance between seeded corners, in analysis pixels.
  corner_min_distance_px: 6
  # Side of the Lucas-Kanade search window, in analysis pixels (odd).
  flow_window_px: 21
  # Pyramid levels of the Lucas-Kanade tracker above the base image.
  flow_pyramid_levels: 3
  # A corner is dropped when tracking it back lands farther than this (analysis pixels).
  forward_backward_px: 1
  # RANSAC inlier threshold of the motion fit, in analysis pixels.
  ransac_threshold_px: 2
  # Fewer tracked inlier corners than this: tracking is lost (overlap unknown).
  min_tracked_points: 15
  # Motion cue for the blur that sharpness misses when noise or marine snow, not the floor, set
  # it: a frame whose image velocity since the previous trackable frame departs from the median
  # velocity of the recent frames by more than this (analysis pixels per second) is blurred,
  # since blur length is image speed times exposure; <= 0 turns the cue off.
  max_motion_jerk_px_per_s: 36
  # Frames whose motion makes up that median...
  motion_reference_frames: 30
  # ...and how many of them it needs before the cue judges (a shake early in a dive).
  motion_min_reference_frames: 5
  # The cue starts judging once this many consecutive motions agree with their median within
  # the jerk threshold, and the first pair waits for that: a dive that starts in a shake would
  # otherwise make the shake its reference and take its first pair on a blurred instant (a slow
  # sway agrees with itself over 5 frames, not over 8).
  motion_settle_frames: 8
  # After this many trackable frames without agreement the cue judges against the last motions
  # anyway and the first pair is taken; 0: no wait (judging once motion_min_reference_frames
  # motions are in).
  motion_settle_max_frames: 30
  # The motion has changed for good (a turn, a new heading after a shake) when the last this
  # many motions, jerky or not, agree with their own median within the jerk threshold while the
  # reference disagrees: they become the reference. A shake's motions swing and never agree; 0:
  # only a run of jerky motions lasting half a reference switches it.
  motion_change_frames: 8
  # A motion fit with fewer RANSAC inliers than this fraction of the tracked corners gives no
  # verdict: in turbid water corners on noise and drifting snow disagree and the fit is unsure.
  motion_min_inlier_fraction: 0.5
  # Frames within this many frames of a blurred one, either side, are not selected: a shake's
  # first and last frames and its turning point move too little to be flagged themselves.
  blur_guard_frames: 3

# Scheduling and outputs of whole-dive runs.
run:
  # Worker threads of the flow graph's arena; 0 uses every core.
  threads: 0
  # Stereo pairs in flight between the source and the sink (bounds memory, not the dive length).
  max_pairs_in_flight: 4
  # Seconds between plain progress lines when stderr is not a terminal.
  progress_interval_s: 5
  # Write each pair's valid points to pairs/<index>/points.ply.
  write_pair_points: true
  # Write the map's mesh, points and trajectory every this many pairs (0: at the end only), so
  # that a user can look at the map mid-dive.
  snapshot_every_pairs: 10
  # A segment run (--segment START:END) also covers this many seconds after END, so that
  # consecutive segments share a stretch of the dive from which `reefmesh merge` registers one to
  # the other: at 0.4 m/s and 2 m altitude, 5 s is about one image footprint of travel.
  segment_overlap_s: 5
  # Hand the allocator's free memory back to the system after every this many pairs (0: never):
  # otherwise the peak of a moment when pairs, adjustment and motion stereo overlap stays
  # resident, and a long dive's RSS climbs with the number of such peaks.
  release_memory_every_pairs: 1

# Dense points by semi-global matching, fused into the map between the features.
dense:
  # Compute dense points and fuse them into the map.
  enabled: true
  # Match at most this wide, pixels: wider pairs are scaled down to it (never up), so the cost and
  # the point density per image do not depend on the camera's resolution.
  max_width_px: 640
  # Nearest depth searched, metres (sets SGBM's largest disparity).
  min_depth_m: 0.7
  # Farthest depth searched, metres (sets SGBM's smallest disparity).
  max_depth_m: 6
  # SGBM matching block side, pixels (odd).
  block_size: 5
  # SGBM uniqueness margin, percent: the best cost must beat the second best by this much.
  uniqueness_ratio: 10
  # Block side and uniqueness margin for pairs reconstructed with marine snow suppressed
  # (enhance.snow): dim, noisy water needs larger blocks and a stricter margin.
  snow_block_size: 11
  snow_uniqueness_ratio: 25
  # Speckle filter: connected disparity regions smaller than this many pixels are dropped...
  speckle_window_px: 100
  # ...where neighbours differ by at most this many disparity pixels.
  speckle_range_px: 2
  # Largest left-right disparity disagreement, pixels at the matching resolution.
  max_lr_difference_px: 1
  # Keep one point per this many pixels in each direction of the matching resolution.
  sample_stride_px: 2
  # Left pixels closer to the left edge than this percentile of their row's disparities are
  # dropped: the right camera does not see them, and SGBM gives them a false, too-far match.
  edge_disparity_percentile: 90
  # Search only the depths of the pair's own stereo points (their 2nd to 98th percentile, widened
  # by this fraction either way) when it has at least points_bound_min_points of them; < 0 (the
  # default) keeps min_depth_m..max_depth_m. Measured and not adopted: on the clear dives it
  # raised completeness 0.909 -> 0.913 but the median error 4.68 -> 5.00 mm (docs/map.md).
  points_depth_margin: -1
  points_bound_min_points: 20
  # A dense disparity farther than this many pixels (matching resolution) from the median
  # disparity of the pair's points_support_count stereo points nearest to it is dropped: in
  # turbid water SGBM locks onto noise and snow over whole patches that the speckle filter keeps
  # (1.5-6 % of a turbid pair's samples off by over 15 cm); <= 0 turns the check off.
  max_points_disagreement_px: 2.5
  # The same for pairs reconstructed with marine snow suppressed, whose SGBM is noisier.
  snow_max_points_disagreement_px: 1.0
  # Stereo points whose median disparity a dense pixel is checked against; a pair with fewer
  # points is not checked.
  points_support_count: 5
  # The nearest points are found once per cell of this side, pixels at the matching resolution.
  points_support_cell_px: 8

# The growing map: registration, bundle adjustment, fusion.
map:
  # Registration of each pair to the map.
  registration:
    # Register against the landmarks seen in the last this many registered pairs (turbid pairs lie
    # 4-10 frames apart, so a new pair still overlaps the 5th before it: longer tracks).
    window_pairs: 5
    # Lowe ratio of descriptor matches between the new pair's points and the landmarks.
    ratio: 0.8
    # A pair with fewer valid points is not added to the map.
    min_points: 10
    # Fewer PnP inliers than this: the pair cannot be registered.
    min_inliers: 20
    # Up to this many consecutive pairs that cannot be registered are skipped (left out of the
    # map) while the next pair tries the same map; one more and tracking is lost: that pair starts
    # a new segment. A blurred instant or a burst of snow then costs a pair, not a segment.
    max_skipped_pairs: 2
    # RANSAC inlier threshold, original left pixels.
    ransac_threshold_px: 2
    # RANSAC iteration limit (seeded, so runs repeat exactly).
    ransac_iterations: 1000
    # RANSAC confidence in (0, 1).
    ransac_confidence: 0.999
    # An inlier joins the landmark's track only if the pair's own 3D point (stereo or dense) lies
    # within this fraction of its depth from the landmark (guards tracks against repeated
    # texture).
    max_track_disagreement: 0.03
    # Keypoints with a dense depth (no stereo match) that become landmarks, per pair, strongest
    # first: they give registration many more 2D-3D matches than the stereo points alone.
    max_dense_landmarks: 1500
    # Guided matching: the strongest this many keypoints are matched to the newest pair's
    # landmarks first, and the pose they give predicts where each landmark appears; every
    # keypoint is then compared only with the landmarks projected near it. 0, or no seed pose:
    # every keypoint against every landmark (keypoints x landmarks descriptor distances, the
    # slowest stage of a run).
    guided_seed_keypoints: 1500
    # Radius around a landmark's predicted position searched for its keypoint, pixels (> 0).
    guided_radius_px: 4
    # A guided match's descriptor distance must be at most this quantile of the seed inliers'
    # distances, in [0, 1] (the ratio test cannot judge a keypoint with a single candidate).
    guided_distance_quantile: 1
    # When no pose is found, the matching is tried once more guided by the pose predicted at
    # constant velocity from the two newest pairs, comparing each keypoint with the landmarks
    # projected within this radius, pixels: in turbid water the strongest keypoints are mostly marine snow,
    # so neither the seed nor all-against-all matching finds the floor. 0 turns it off.
    fallback_radius_px: 40
    # When that finds no pose either (after a gap of a second: the prediction misses by tens of
    # pixels, and a 40 px radius lets marine snow and repeated texture win the ratio test), and
    # the window holds two pairs for a velocity, the prediction is shifted over a grid of steps
    # of this radius, pixels, and the shift with the most matches within it is kept. 0 turns
    # this rescue off.
    rescue_radius_px: 8
    # The rescue's shifts go up to this many pixels either way in x and y.
    rescue_search_px: 40
    # A pose of the fallback or the rescue is refused when fewer than min_depth_points of its
    # inliers have a depth of their own, or fewer than this fraction of those put their landmark
    # within max_track_disagreement of it: the matches then fit a wrong pose (snow, repeated
    # texture), which would bend the map. 0 turns the check off.
    min_depth_agreement: 0.8
    # See min_depth_agreement.
    min_depth_points: 10
  # Landmarks triangulated from two consecutive left images.
  two_view:
    # Triangulate depthless keypoints matched between the newest two pairs' left images.
    enabled: true
    # Lowe ratio of their descriptor matches.
    ratio: 0.8
    # Match each keypoint only against keypoints of the other image within this distance of its
    # epipolar line under the two registered poses, pixels (ratio test among those); 0 matches
    # against all depthless keypoints.
    max_epipolar_px: 0
    # Smallest angle between the two lines of sight, degrees (depth is ill-posed below it).
    min_parallax_deg: 2
    # Largest reprojection error in either image, pixels.
    max_error_px: 1.5
    # A depthless keypoint that is a PnP inlier of a landmark joins its track (adds a view).
    join_depthless_inliers: true
    # Landmarks seen only by left cameras (no stereo point) take part in registration and bundle
    # adjustment; false keeps them for the surface only, so their weaker depth cannot pull poses.
    constrain_poses: true
  # Windowed bundle adjustment.
  bundle_adjustment:
    # Refine the last pairs' poses and landmarks after each registration.
    enabled: true
    # Poses refined: the last this many registered pairs, of which the oldest stays fixed
    # (8 against 5: lower trajectory error on 4 of 6 test dives, equal on the others; docs/map.md).
    window_pairs: 8
    # Levenberg-Marquardt iteration limit per adjustment.
    max_iterations: 15
    # Huber loss scale, pixels: observations beyond it count linearly, not quadratically.
    huber_px: 1
    # A landmark the adjustment moves behind a camera that sees it or farther than this from it is
    # dropped: a point whose rays are nearly parallel can run off along them (> 0).
    max_landmark_depth_m: 30
    # An observation whose keypoint has a dense (SGBM) depth but no stereo match is adjusted in
    # both cameras, its right position the dense point's projection, as a stereo point is; off:
    # in the left camera only, with no depth constraint.
    dense_depth_residuals: true
  # Fusion of points into the height map and its mesh.
  fusion:
    # Side of one map cell on the seafloor plane, metres (bounds the mesh density).
    cell_size_m: 0.02
    # A cell becomes a mesh vertex once its accepted samples weigh this much.
    min_cell_weight: 1
    # Samples a cell needs before it rejects outliers.
    outlier_min_samples: 3
    # A sample is rejected when its height is more than this many standard deviations from the
    # cell's mean...
    outlier_sigmas: 3
    # ...and more than this far from it, metres (noise floor, so tight cells do not reject noise).
    outlier_min_m: 0.03
    # Drop a mesh triangle whose longest 3D edge exceeds this many cell sizes (holes stay holes).
    max_edge_cells: 6
  # Dense points from each pair's left image and the next pair's, where stereo has none.
  motion_stereo:
    # Match consecutive pairs' left images and fuse their points where stereo has none.
    enabled: true
    # Match at most this wide, pixels: wider images are scaled down to it (never up).
    max_width_px: 640
    # Smallest angle the baseline subtends at the middle of the depth range, degrees; shorter
    # motion is skipped (depth would be ill-posed).
    min_parallax_deg: 4
    # The disparity search spans the given depth range widened by this fraction on both ends.
    depth_margin: 0.3
    # Skip a pair of views whose search would need more disparities than this (very deep relief).
    max_disparities: 256
    # The rectified canvas grows to hold the whole reference image, up to this many times the
    # image's width and height (beyond, the rectified images are scaled down to fit).
    max_canvas_scale: 1.5
    # SGBM matching block side, pixels (odd); larger than the stereo's 5, as the views differ
    # more.
    block_size: 11
    # SGBM uniqueness margin, percent.
    uniqueness_ratio: 20
    # Speckle filter: connected disparity regions smaller than this many pixels are dropped...
    speckle_window_px: 100
    # ...where neighbours differ by at most this many disparity pixels.
    speckle_range_px: 2
    # Largest left-right disparity disagreement, pixels at the matching resolution.
    max_lr_difference_px: 1
    # OpenCV's 3-path SGBM (MODE_SGBM_3WAY), which runs on OpenCV's threads, instead of 5 paths:
    # the map stage is serial, so this shortens it on a multi-core machine.
    three_way: false
    # Keep one point per this many pixels in each direction of the matching resolution.
    sample_stride_px: 2
    # Reference pixels nearer the start of the other view's content in their rectified row than
    # this percentile of the row's disparities are dropped: their partner is outside that view,
    # and SGBM gives them a false, too-deep match.
    edge_disparity_percentile: 90
    # Where the reference image's stereo dense points give a depth (their mean over a cell of
    # agreement_cell_px), a point farther than this fraction of that depth from it is not fused
    # (a wrong match of either); 0 fuses it anyway.
    max_stereo_disagreement: 0.03
    # Side of those cells, pixels at the matching size.
    agreement_cell_px: 4
    # Where no stereo dense point lies in its cell (the left strip the right camera misses), a
    # point farther than this fraction of depth from the median depth of the support_count stereo
    # dense points nearest to it is not fused; 0 fuses it anyway.
    max_support_disagreement: 0.05
    # Stereo dense points whose median depth that check takes.
    support_count: 5
    # > 0: fuse a point only if its cell (this many pixels square at the matching size) holds no
    # stereo dense point, so motion stereo only fills stereo's gaps; 0: fuse it there too
    # (checked as above: its longer baseline makes it the more accurate one; docs/map.md).
    fill_cell_px: 0
    # Fusion weight of one point (the map's dense_weight is that of a stereo dense point).
    weight: 0.25
    # Match each pair's left image against a pair behind it too, not only one ahead (a
    # segment's last pairs, with none ahead, always use one behind).
    both_neighbours: false
    # A partner is the nearest of this many pairs ahead (or behind) whose motion suffices
    # (min_parallax_deg): turbid dives, where the selector often loses tracking, select pairs a
    # few frames apart. 1 takes the neighbours only.
    partner_search_pairs: 4
  # Joining the segments of a run after tracking was lost, at its end.
  join:
    # Register each segment to the one before it at the end of the run and join those that fit.
    enabled: true
    # Pairs taken from each side of a break: the earlier segment's last, the later one's first.
    end_pairs: 3
    # The registration of the two ends (rigid_3d or pnp, thresholds, inliers needed).
    alignment:
      # rigid_3d (3D-3D RANSAC + least squares) or pnp (later keypoints against earlier 3D points).
      method: rigid_3d
      # Lowe ratio of descriptor matches between a later pair and an earlier pair, in (0, 1].
      ratio: 0.8
      # Each later overlap pair is matched with this many earlier overlap pairs, nearest in time.
      pairs_per_pair: 2
      # rigid_3d: a match is an inlier when its two points lie within this fraction of their depth
      # of each other after the fit (stereo depth error grows with depth; as map.registration's
      # max_track_disagreement).
      inlier_depth_fraction: 0.03
      # pnp: inlier threshold, original left pixels.
      ransac_threshold_px: 2
      # RANSAC hypotheses (rigid_3d: over all matches; pnp: per later pair), seeded.
      ransac_iterations: 2000
      # rigid_3d: rounds of inlier re-selection and least squares after RANSAC.
      refine_rounds: 3
      # Fewer inliers than this: the join fails (the later segment stays in its own frame).
      min_inliers: 30
  # Fusion weight of a landmark per pair that saw it.
  landmark_weight: 1
  # Fusion weight of one dense (semi-global matching) point: a cell needs several agreeing dense
  # samples (or a landmark) to become a vertex, which filters stray SGBM matches.
  dense_weight: 0.25

# Reef metrics of the mesh per cell of the seafloor plane (metrics.csv).
metrics:
  # Side of the square grid cells on the seafloor plane, metres; the grid is anchored at the plane
  # origin (cell ix covers u in [ix * cell_size_m, (ix + 1) * cell_size_m)).
  cell_size_m: 1
  # Refuse (InputError) grids whose bounding box over the mesh has more cells than this: a cell
  # size far too small for the mapped area.
  max_cells: 1000000

# The shaded top view of the mesh with the camera track (preview.png).
preview:
  # Longest side of the whole image, pixels (the map keeps metres per pixel equal in both axes).
  max_side_px: 1200
  # Empty border around the map, pixels.
  margin_px: 20
  # Height of the band under the map for the scale bar and the height legend, pixels.
  legend_band_px: 50
  # OpenCV colormap id for height, cv::COLORMAP_* in [0, 21]; 20 is COLORMAP_TURBO.
  colormap: 20
  # Heights below / above these percentiles of the mesh's vertex heights get the end colours, so
  # that a few outliers do not wash out the colours; in [0, 100], low < high.
  height_percentile_low: 1
  height_percentile_high: 99
  # Weight of the hill shading in [0, 1]: 0 colours by height only.
  hillshade_strength: 0.6
  # Sun for the hill shading: azimuth from the map's up (+v) toward right (+u), and altitude above
  # the plane, degrees.
  sun_azimuth_deg: 315
  sun_altitude_deg: 45
  # Camera track line thickness and start marker radius, pixels.
  track_thickness_px: 2
  start_radius_px: 6

# Joining segment runs of one dive (reefmesh merge).
merge:
  # Registration of each segment to the one before it, from their overlap alone.
  alignment:
    # rigid_3d (3D-3D RANSAC + least squares) or pnp (later keypoints against earlier 3D points).
    method: rigid_3d
    # Lowe ratio of descriptor matches between a later pair and an earlier pair, in (0, 1].
    ratio: 0.8
    # Each later overlap pair is matched with this many earlier overlap pairs, nearest in time.
    pairs_per_pair: 2
    # rigid_3d: a match is an inlier when its two points lie within this fraction of their depth
    # of each other after the fit (stereo depth error grows with depth; as map.registration's
    # max_track_disagreement).
    inlier_depth_fraction: 0.03
    # pnp: inlier threshold, original left pixels.
    ransac_threshold_px: 2
    # RANSAC hypotheses (rigid_3d: over all matches; pnp: per later pair), seeded.
    ransac_iterations: 2000
    # rigid_3d: rounds of inlier re-selection and least squares after RANSAC.
    refine_rounds: 3
    # Fewer inliers than this: the join fails (the later segment stays in its own frame).
    min_inliers: 30
  # Merged surface source: mesh_vertices re-fuses the segments' mesh vertices (each one cell's
  # weight; both segments' vertices in an overlap) into one new height map with map.fusion;
  # pair_points re-fuses each pair once (before the middle of an overlap from the earlier segment,
  # after it from the later) from its checkpoint with the map's weights. mesh_vertices measured
  # better or equal on median and completeness on both test dives (docs/segments.md).
  surface: mesh_vertices
