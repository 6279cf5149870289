# The pipeline layer: configuration, commands and (later) the oneTBB flow graph. The CLI
# executable on top stays thin: cli/main.cc lists the subcommands, cli/*_cli.cc hold their flags.
add_library(reefmesh_pipeline STATIC config.cc enhance_command.cc pair_command.cc dive_source.cc
  run_command.cc progress.cc pair_checkpoint.cc map_outputs.cc thread_limit.cc)
target_include_directories(reefmesh_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(reefmesh_pipeline PUBLIC reefmesh_sfm reefmesh_reconstruct reefmesh_sync reefmesh_select
  reefmesh_enhance reefmesh_io reefmesh_util TBB::tbb spdlog::spdlog)

add_executable(reefmesh cli/main.cc cli/command.cc cli/enhance_cli.cc cli/pair_cli.cc cli/config_cli.cc
  cli/run_cli.cc)
set_target_properties(reefmesh PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(reefmesh PRIVATE reefmesh_pipeline CLI11::CLI11 spdlog::spdlog)

# reefmesh eval (eval owner).
target_sources(reefmesh_pipeline PRIVATE eval_command.cc)
target_link_libraries(reefmesh_pipeline PUBLIC reefmesh_eval)
target_sources(reefmesh PRIVATE cli/eval_cli.cc)

# reefmesh calibrate (calibrate owner).
target_sources(reefmesh_pipeline PRIVATE calibrate_command.cc)
target_link_libraries(reefmesh_pipeline PUBLIC reefmesh_calib TBB::tbb opencv_videoio)
target_sources(reefmesh PRIVATE cli/calibrate_cli.cc)

# reefmesh synth (synth owner).
target_sources(reefmesh_pipeline PRIVATE synth_command.cc)
target_link_libraries(reefmesh_pipeline PUBLIC reefmesh_synth TBB::tbb)
target_sources(reefmesh PRIVATE cli/synth_cli.cc)

# reefmesh study (study owner).
target_sources(reefmesh_pipeline PRIVATE study_command.cc study_report.cc)
target_link_libraries(reefmesh_pipeline PUBLIC reefmesh_study TBB::tbb)
target_sources(reefmesh PRIVATE cli/study_cli.cc)

# reefmesh batch scan|run|summary (issue 9).
target_sources(reefmesh_pipeline PRIVATE batch_command.cc batch_slurm.cc)
target_link_libraries(reefmesh_pipeline PUBLIC reefmesh_batch reefmesh_calib)
target_sources(reefmesh PRIVATE cli/batch_cli.cc)

# reefmesh merge (segments owner).
target_sources(reefmesh_pipeline PRIVATE merge_command.cc)
target_sources(reefmesh PRIVATE cli/merge_cli.cc)
