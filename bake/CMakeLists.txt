# cloudbake::bake — instances and fields, noise, density, baking and VDB output (the files
# are read by cloudbake::format); and the
# `cloudbake` executable (a flag parser over the library).
# OpenVDB's headers are compiled only in baker.cpp, vdb_io.cpp, vdb_writer.cpp, merge.cpp and
# mesh_depth.cpp.
# Google Highway (libhwy-dev): SIMD noise with the target chosen at run time. Found as a plain
# library (no pkg-config), so the exported package needs nothing more than its file.
find_path(CLOUDBAKE_HWY_INCLUDE_DIR hwy/highway.h REQUIRED)
find_library(CLOUDBAKE_HWY_LIBRARY NAMES hwy REQUIRED)

# The lean part: baked leaves (LeafGrid) and their .vdb writer, without OpenVDB (no OpenVDB
# header, no libopenvdb: only Blosc, TBB and cloudbake::common), so an executable that links
# only this bakes and writes without loading libopenvdb (tests/bake: leaf_vdb_smoke).
find_path(CLOUDBAKE_BLOSC_INCLUDE_DIR blosc.h REQUIRED)
find_library(CLOUDBAKE_BLOSC_LIBRARY NAMES blosc REQUIRED)
add_library(cloudbake_bake_lean STATIC
  src/leaf_grid.cpp
  src/leaf_vdb.cpp
  src/vdb_file.cpp
)
add_library(cloudbake::bake_lean ALIAS cloudbake_bake_lean)
set_target_properties(cloudbake_bake_lean PROPERTIES EXPORT_NAME bake_lean)
target_include_directories(cloudbake_bake_lean PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CLOUDBAKE_BLOSC_INCLUDE_DIR})
target_link_libraries(cloudbake_bake_lean
  PUBLIC cloudbake::format cloudbake::common TBB::tbb
  PRIVATE ${CLOUDBAKE_BLOSC_LIBRARY} $<BUILD_INTERFACE:cloudbake_warnings>)

add_library(cloudbake_bake STATIC
  src/noise.cpp
  src/noise_simd.cpp
  src/variation.cpp
  src/instance.cpp
  src/field.cpp
  src/density.cpp
  src/mesh_depth.cpp
  src/baker.cpp
  src/vdb_io.cpp
  src/vdb_writer.cpp
  src/tiles.cpp
  src/merge.cpp
  src/animation.cpp
  src/job.cpp
  src/tile_jobs.cpp
)
add_library(cloudbake::bake ALIAS cloudbake_bake)
set_target_properties(cloudbake_bake PROPERTIES EXPORT_NAME bake)
# Bit-identical noise on every SIMD target and the scalar path: no fused multiply-adds anywhere
# in the noise (noise_simd.cpp is compiled once per target, several of which have FMA).
set_source_files_properties(src/noise.cpp src/noise_simd.cpp src/density.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
target_include_directories(cloudbake_bake PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CLOUDBAKE_HWY_INCLUDE_DIR})
target_link_libraries(cloudbake_bake
  PUBLIC cloudbake::bake_lean cloudbake::format cloudbake::common TBB::tbb
  PRIVATE OpenVDB::openvdb ${CLOUDBAKE_HWY_LIBRARY} $<BUILD_INTERFACE:cloudbake_warnings>)

add_executable(cloudbake main.cpp)
target_link_libraries(cloudbake PRIVATE cloudbake::bake CLI11::CLI11 cloudbake_warnings)
