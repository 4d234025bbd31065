# cloudbake::bake — instances and fields, noise, density, baking and VDB output (the files
# are read by cloudbake::format); and the two builds of the `cloudbake` executable (a flag
# parser over the library; see bake/include/cloudbake/bake/backend.h):
#   cloudbake          the lean backend only, linked without libopenvdb: bakes templates and
#                      scenes without meshes into .vdb, and hands every other run to
#   cloudbake-openvdb  the same program with the OpenVDB backend (installed in libexec/cloudbake/).
# OpenVDB's headers are compiled only in baker_openvdb.cpp, vdb_io.cpp, vdb_writer.cpp,
# merge.cpp and mesh_depth.cpp.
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
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CLOUDBAKE_BLOSC_INCLUDE_DIR}
  # The format's codes (header only) until the lean writer is retired.
  ${PROJECT_SOURCE_DIR}/vdb/include)
target_link_libraries(cloudbake_bake_lean
  PUBLIC cloudbake::format cloudbake::common TBB::tbb
  PRIVATE ${CLOUDBAKE_BLOSC_LIBRARY} $<BUILD_INTERFACE:cloudbake_warnings>)

# The rest of the bake that needs no OpenVDB (noise, density, the leaf list, the lean bake,
# the job), compiled once for the library and the lean executable. Not a library of its own:
# density.cpp calls MeshDepth, which is OpenVDB's meshToVolume in the library
# (mesh_depth.cpp) and the hand-over to cloudbake-openvdb in the lean executable
# (mesh_depth_lean.cpp).
add_library(cloudbake_bake_core OBJECT
  src/noise.cpp
  src/noise_simd.cpp
  src/variation.cpp
  src/instance.cpp
  src/field.cpp
  src/density.cpp
  src/baker.cpp
  src/leaf_bake.cpp
  src/tiles.cpp
  src/animation.cpp
  src/job.cpp
)
# Bit-identical noise on every SIMD target and the scalar path: no fused multiply-adds anywhere
# in the noise (noise_simd.cpp is compiled once per target, several of which have FMA).
set_source_files_properties(src/noise.cpp src/noise_simd.cpp src/density.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
target_include_directories(cloudbake_bake_core PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR} ${CLOUDBAKE_HWY_INCLUDE_DIR})
target_link_libraries(cloudbake_bake_core PRIVATE cloudbake::bake_lean cloudbake_warnings)

add_library(cloudbake_bake STATIC
  $<TARGET_OBJECTS:cloudbake_bake_core>
  src/mesh_depth.cpp
  src/baker_openvdb.cpp
  src/backend_openvdb.cpp
  src/vdb_io.cpp
  src/vdb_writer.cpp
  src/merge.cpp
  src/tile_jobs.cpp
)
add_library(cloudbake::bake ALIAS cloudbake_bake)
set_target_properties(cloudbake_bake PROPERTIES EXPORT_NAME bake)
target_include_directories(cloudbake_bake PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CLOUDBAKE_HWY_INCLUDE_DIR})
target_link_libraries(cloudbake_bake
  PUBLIC cloudbake::bake_lean cloudbake::format cloudbake::common TBB::tbb
  PRIVATE OpenVDB::openvdb ${CLOUDBAKE_HWY_LIBRARY} $<BUILD_INTERFACE:cloudbake_warnings>)

# The full build: every input, format and form (plan, merge).
add_executable(cloudbake-openvdb main.cpp)
target_link_libraries(cloudbake-openvdb PRIVATE cloudbake::bake CLI11::CLI11 cloudbake_warnings)

# The lean build: no libopenvdb in the process (backend.h).
add_executable(cloudbake main.cpp
  $<TARGET_OBJECTS:cloudbake_bake_core>
  src/openvdb_exec.cpp
  src/mesh_depth_lean.cpp)
target_compile_definitions(cloudbake PRIVATE CLOUDBAKE_LEAN)
target_include_directories(cloudbake PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cloudbake PRIVATE cloudbake::bake_lean ${CLOUDBAKE_HWY_LIBRARY} CLI11::CLI11 cloudbake_warnings)
# Where the lean build finds the full one once installed: relative to bin/, and absolute.
cmake_path(ABSOLUTE_PATH CMAKE_INSTALL_LIBEXECDIR BASE_DIRECTORY "${CMAKE_INSTALL_PREFIX}" OUTPUT_VARIABLE _cloudbake_libexec)
file(RELATIVE_PATH _cloudbake_bin_to_libexec "${CMAKE_INSTALL_FULL_BINDIR}" "${_cloudbake_libexec}")
target_compile_definitions(cloudbake PRIVATE
  CLOUDBAKE_OPENVDB_FROM_BIN="${_cloudbake_bin_to_libexec}/cloudbake/cloudbake-openvdb"
  CLOUDBAKE_OPENVDB_INSTALLED="${_cloudbake_libexec}/cloudbake/cloudbake-openvdb")
add_dependencies(cloudbake cloudbake-openvdb)
