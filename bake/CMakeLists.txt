# cloudbake::bake — instances and fields, noise, density, baking and VDB output (the files
# are read by cloudbake::format); and the `cloudbake` executable, a flag parser over it.
# Sources by concern under src/: model/ (noise, density, variation, instances, fields,
# meshes, animation), bake/ (the candidate leaves and the bake into an OpenVDB FloatGrid),
# output/ (the .vdb writer and .nvdb), tiles/ (tiles, plan, merge), jobs/ (one run).
# include/cloudbake/bake/ holds only the headers a consumer of cloudbake::bake needs (they
# include no OpenVDB header); the others sit next to their .cpp.
# Google Highway (libhwy-dev): SIMD noise with the target chosen at run time. Found as a plain
# library (no pkg-config), so the exported package needs nothing more than its file.
find_path(CLOUDBAKE_HWY_INCLUDE_DIR hwy/highway.h REQUIRED)
find_library(CLOUDBAKE_HWY_LIBRARY NAMES hwy REQUIRED)

add_library(cloudbake_bake STATIC
  src/model/noise.cpp
  src/model/noise_simd.cpp
  src/model/variation.cpp
  src/model/instance.cpp
  src/model/field.cpp
  src/model/density.cpp
  src/model/mesh_depth.cpp
  src/model/animation.cpp
  src/bake/plan.cpp
  src/bake/baker.cpp
  src/bake/leaf_arena.cpp
  src/bake/velocity_shell.cpp
  src/output/vdb_file.cpp
  src/output/vdb_writer.cpp
  src/output/vdb_io.cpp
  src/output/lod.cpp
  src/tiles/tiles.cpp
  src/tiles/merge.cpp
  src/tiles/tile_jobs.cpp
  src/jobs/job.cpp
  src/jobs/metadata.cpp
  src/jobs/in_memory.cpp
  src/weather/map.cpp
  src/weather/placement.cpp
)
# The weather map reader (OpenImageIO) is a module loaded on demand, as cloudrender's EXR
# writer is: OIIO's dependency tree costs more start-up time than a small bake
# (src/weather/map_plugin.cpp). Debian's OpenImageIO target is unusable (render/CMakeLists.txt).
find_library(CLOUDBAKE_BAKE_OIIO_LIBRARY NAMES OpenImageIO REQUIRED)
add_library(cloudbake_bake_map MODULE src/weather/map_plugin.cpp)
set_target_properties(cloudbake_bake_map PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  EXPORT_NAME bake_map)
target_link_libraries(cloudbake_bake_map PRIVATE ${CLOUDBAKE_BAKE_OIIO_LIBRARY} cloudbake_warnings)

# Bit-identical noise on every SIMD target and the scalar path: no fused multiply-adds anywhere
# in the noise (noise_simd.cpp is compiled once per target, several of which have FMA).
set_source_files_properties(src/model/noise.cpp src/model/noise_simd.cpp src/model/density.cpp
  PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
add_library(cloudbake::bake ALIAS cloudbake_bake)
set_target_properties(cloudbake_bake PROPERTIES EXPORT_NAME bake)
target_include_directories(cloudbake_bake PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src ${CLOUDBAKE_HWY_INCLUDE_DIR})
target_link_libraries(cloudbake_bake
  PUBLIC cloudbake::format cloudbake::common TBB::tbb
  PRIVATE cloudbake::vdb OpenVDB::openvdb ${CLOUDBAKE_HWY_LIBRARY} ${CMAKE_DL_LIBS} $<BUILD_INTERFACE:cloudbake_warnings>)
# The map module: beside the executable, relative to it once installed (bin/ → lib/cloudbake/),
# in the build tree, at its install path.
add_dependencies(cloudbake_bake cloudbake_bake_map)
cmake_path(ABSOLUTE_PATH CLOUDBAKE_INSTALL_MODULEDIR BASE_DIRECTORY "${CMAKE_INSTALL_PREFIX}"
  OUTPUT_VARIABLE _cloudbake_bake_module_dir)
file(RELATIVE_PATH _cloudbake_bake_bin_to_module "${CMAKE_INSTALL_FULL_BINDIR}" "${_cloudbake_bake_module_dir}")
set_source_files_properties(src/weather/map.cpp PROPERTIES COMPILE_DEFINITIONS
  "CLOUDBAKE_BAKE_MAP_MODULE=\"$<TARGET_FILE:cloudbake_bake_map>\";CLOUDBAKE_BAKE_MAP_MODULE_FROM_BIN=\"${_cloudbake_bake_bin_to_module}/$<TARGET_FILE_NAME:cloudbake_bake_map>\";CLOUDBAKE_BAKE_MAP_MODULE_INSTALLED=\"${_cloudbake_bake_module_dir}/$<TARGET_FILE_NAME:cloudbake_bake_map>\"")

# huge_page_buffers.cpp: the executable's own operator new[] for the grid's leaf buffers.
add_executable(cloudbake main.cpp huge_page_buffers.cpp)
target_link_libraries(cloudbake PRIVATE cloudbake::bake cloudbake::vdb CLI11::CLI11 cloudbake_warnings)
