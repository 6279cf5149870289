# One library per layer; each links only the layers below it:
#   util -> io -> enhance -> features -> geometry -> mesh
function(reefmesh_layer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(reefmesh_${name} STATIC ${ARG_SOURCES})
  target_include_directories(reefmesh_${name} PUBLIC ${PROJECT_SOURCE_DIR}/src ${CMAKE_BINARY_DIR}/generated)
  target_link_libraries(reefmesh_${name} PUBLIC ${ARG_DEPS})
endfunction()

add_subdirectory(util)
add_subdirectory(io)
add_subdirectory(enhance)
add_subdirectory(features)
add_subdirectory(geometry)
add_subdirectory(mesh)
add_subdirectory(reconstruct)
add_subdirectory(eval)
add_subdirectory(select)
add_subdirectory(sync)
