add_executable(clahe_benchmark enhance/clahe_benchmark.cc)
target_link_libraries(clahe_benchmark PRIVATE reefmesh_enhance opencv_imgcodecs benchmark::benchmark)
target_compile_definitions(clahe_benchmark PRIVATE REEFMESH_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
