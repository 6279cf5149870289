include(GoogleTest)
set(REEFMESH_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# reefmesh_test(<name> SOURCES ... DEPS ... [TIMEOUT s]): one GoogleTest binary, its cases
# registered in CTest (600 s each unless TIMEOUT says otherwise).
function(reefmesh_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    REEFMESH_TEST_DATA_DIR="${REEFMESH_TEST_DATA_DIR}"
    REEFMESH_BINARY="$<TARGET_FILE:reefmesh>")
  # COST: ctest -j starts the costliest first; a fresh build has no timings, so the timeout says.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${ARG_TIMEOUT} COST ${ARG_TIMEOUT})
endfunction()

reefmesh_test(util_test SOURCES util/options_io_test.cc util/atomic_file_test.cc DEPS reefmesh_util)
reefmesh_test(io_test SOURCES io/image_io_test.cc io/calibration_test.cc io/ply_test.cc io/colmap_model_test.cc DEPS reefmesh_io)
reefmesh_test(enhance_test SOURCES enhance/clahe_test.cc enhance/enhance_test.cc DEPS reefmesh_enhance reefmesh_io opencv_imgcodecs)
reefmesh_test(pipeline_test SOURCES pipeline/config_test.cc pipeline/thread_limit_test.cc DEPS reefmesh_pipeline)
reefmesh_test(cli_test SOURCES cli/cli_test.cc DEPS opencv_core opencv_imgcodecs)
add_dependencies(cli_test reefmesh)

# Per-pair pipeline layers (issue 3). Each list is owned by that layer's author.
set(FEATURES_TEST_SOURCES features/detect_test.cc features/match_test.cc features/opencv_sift_test.cc features/outlier_rule_test.cc)
set(GEOMETRY_TEST_SOURCES geometry/stereo_rig_test.cc geometry/triangulation_test.cc geometry/match_filter_test.cc geometry/subpixel_test.cc geometry/propagation_test.cc geometry/plane_smoothing_test.cc geometry/middlebury_test.cc geometry/dense_stereo_test.cc geometry/motion_stereo_test.cc geometry/vertical_alignment_test.cc)
set(MESH_TEST_SOURCES mesh/delaunay_surface_test.cc mesh/reef_metrics_test.cc mesh/preview_test.cc mesh/height_map_test.cc)
reefmesh_test(features_test SOURCES ${FEATURES_TEST_SOURCES} DEPS reefmesh_features opencv_imgcodecs)
reefmesh_test(geometry_test SOURCES ${GEOMETRY_TEST_SOURCES} DEPS reefmesh_geometry opencv_imgcodecs)
reefmesh_test(mesh_test SOURCES ${MESH_TEST_SOURCES} DEPS reefmesh_mesh opencv_imgcodecs)

reefmesh_test(reconstruct_test SOURCES reconstruct/pair_reconstruction_test.cc DEPS reefmesh_reconstruct reefmesh_io opencv_imgcodecs opencv_calib3d opencv_imgproc)

# The growing map of issue 7: registration, bundle adjustment, fusion; its per-pair checkpoint.
reefmesh_test(sfm_test SOURCES sfm/map_builder_test.cc sfm/segment_join_test.cc DEPS reefmesh_sfm)
reefmesh_test(pair_checkpoint_test SOURCES pipeline/pair_checkpoint_test.cc DEPS reefmesh_pipeline)

# reefmesh pair, end to end.
reefmesh_test(pair_cli_test SOURCES cli/pair_cli_test.cc DEPS reefmesh_io opencv_imgcodecs nlohmann_json::nlohmann_json)
add_dependencies(pair_cli_test reefmesh)

# reefmesh eval (eval owner).
reefmesh_test(dive_gt_test SOURCES io/dive_gt_test.cc DEPS reefmesh_io)
reefmesh_test(eval_test SOURCES eval/height_surface_test.cc eval/completeness_test.cc eval/trajectory_error_test.cc eval/eval_test.cc DEPS reefmesh_pipeline reefmesh_eval)
reefmesh_test(eval_cli_test SOURCES eval/eval_cli_test.cc DEPS reefmesh_eval nlohmann_json::nlohmann_json opencv_imgcodecs)
add_dependencies(eval_cli_test reefmesh)

# Pair selection (select owner).
reefmesh_test(select_test SOURCES select/pair_selector_test.cc DEPS reefmesh_select opencv_imgproc)

# Decode and sync (sync owner).
reefmesh_test(video_reader_test SOURCES io/video_reader_test.cc DEPS reefmesh_io PkgConfig::FFMPEG opencv_imgproc)
reefmesh_test(sync_test SOURCES sync/sync_test.cc DEPS reefmesh_sync PkgConfig::FFMPEG opencv_imgproc)

# reefmesh calibrate (calibrate owner).
reefmesh_test(calib_test SOURCES calib/chessboard_test.cc calib/stereo_calibrate_test.cc calib/view_selection_test.cc calib/report_test.cc DEPS reefmesh_calib opencv_imgcodecs)
reefmesh_test(calibrate_command_test SOURCES calib/calibrate_command_test.cc calib/calibrate_cli_test.cc DEPS reefmesh_pipeline opencv_videoio opencv_imgcodecs)
add_dependencies(calibrate_command_test reefmesh)
reefmesh_test(mat_import_test SOURCES io/mat_import_test.cc DEPS reefmesh_io opencv_calib3d)

# Synthetic dives (synth owner).
reefmesh_test(synth_test SOURCES synth/seafloor_test.cc synth/camera_test.cc synth/audio_test.cc
  DEPS reefmesh_synth opencv_calib3d)
reefmesh_test(synth_dive_test SOURCES synth/dive_test.cc
  DEPS reefmesh_pipeline opencv_videoio opencv_features2d opencv_imgproc)
add_dependencies(synth_dive_test reefmesh)
reefmesh_test(video_writer_test SOURCES io/video_writer_test.cc DEPS reefmesh_io opencv_videoio PkgConfig::FFMPEG)

# reefmesh run, the whole-dive flow graph.
reefmesh_test(run_command_test SOURCES pipeline/run_command_test.cc DEPS reefmesh_pipeline PkgConfig::FFMPEG)
# `reefmesh run` as a subprocess (kill -9/SIGTERM and resume, full disk, bad inputs); the
# LD_PRELOAD shim simulates a full disk and slows renames.
add_library(reefmesh_fault_shim SHARED cli/fault_injection_shim.cc)
target_link_libraries(reefmesh_fault_shim PRIVATE ${CMAKE_DL_LIBS})
reefmesh_test(run_cli_test SOURCES cli/run_cli_test.cc DEPS reefmesh_io PkgConfig::FFMPEG opencv_imgproc nlohmann_json::nlohmann_json)
target_compile_definitions(run_cli_test PRIVATE REEFMESH_FAULT_SHIM="$<TARGET_FILE:reefmesh_fault_shim>")
add_dependencies(run_cli_test reefmesh reefmesh_fault_shim)

# reefmesh study (study owner).
reefmesh_test(study_test SOURCES pipeline/study_command_test.cc study/depth_truth_test.cc DEPS reefmesh_pipeline opencv_imgcodecs)

# reefmesh batch (issue 9): card scan and manifest; the command's pieces; the executable on three
# tiny dives (kill -9 of the batch's process group and resume via the fault shim's slow renames).
reefmesh_test(batch_test SOURCES batch/card_scan_test.cc batch/manifest_test.cc DEPS reefmesh_batch)
reefmesh_test(batch_command_test SOURCES pipeline/batch_command_test.cc DEPS reefmesh_pipeline opencv_imgcodecs)
reefmesh_test(batch_cli_test SOURCES cli/batch_cli_test.cc DEPS reefmesh_batch nlohmann_json::nlohmann_json)
target_compile_definitions(batch_cli_test PRIVATE REEFMESH_FAULT_SHIM="$<TARGET_FILE:reefmesh_fault_shim>"
  REEFMESH_TEST_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}/batch_cli_cache")
add_dependencies(batch_cli_test reefmesh reefmesh_fault_shim)
# reefmesh batch slurm: options and scripts; the executable on the same three dives with stand-in
# sbatch/squeue and, when SLURM_CONF is set (.ci/slurm/with-cluster), on a real cluster.
reefmesh_test(batch_slurm_test SOURCES pipeline/batch_slurm_test.cc DEPS reefmesh_pipeline)
reefmesh_test(batch_slurm_cli_test SOURCES cli/batch_slurm_cli_test.cc DEPS nlohmann_json::nlohmann_json)
target_compile_definitions(batch_slurm_cli_test PRIVATE
  REEFMESH_TEST_CACHE_DIR="${CMAKE_CURRENT_BINARY_DIR}/batch_cli_cache")
add_dependencies(batch_slurm_cli_test reefmesh)

# reefmesh run --segment and reefmesh merge (segments owner).
reefmesh_test(segment_alignment_test SOURCES sfm/segment_alignment_test.cc DEPS reefmesh_sfm)
reefmesh_test(segments_cli_test SOURCES cli/segments_cli_test.cc DEPS reefmesh_io nlohmann_json::nlohmann_json)
add_dependencies(segments_cli_test reefmesh)

# synth -> run -> eval on a clear dive: the map's accuracy goals end to end (map owner).
reefmesh_test(run_eval_cli_test SOURCES cli/run_eval_cli_test.cc DEPS nlohmann_json::nlohmann_json)
add_dependencies(run_eval_cli_test reefmesh)
# The same on the 10 s 960x540 turbid dive of docs/map.md (renders for about 2 minutes).
reefmesh_test(turbid_eval_cli_test SOURCES cli/turbid_eval_cli_test.cc DEPS nlohmann_json::nlohmann_json TIMEOUT 1200)
add_dependencies(turbid_eval_cli_test reefmesh)
