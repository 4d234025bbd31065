# cloudbake::bake — instances and fields, noise, density, baking and VDB output (the files
# are read by cloudbake::format); and the
# `cloudbake` executable (a flag parser over the library).
# OpenVDB's headers are compiled only in baker.cpp and vdb_io.cpp.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HWY REQUIRED IMPORTED_TARGET libhwy)

add_library(cloudbake_bake STATIC
  src/noise.cpp
  src/noise_simd.cpp
  src/variation.cpp
  src/instance.cpp
  src/field.cpp
  src/density.cpp
  src/baker.cpp
  src/vdb_io.cpp
  src/job.cpp
)
add_library(cloudbake::bake ALIAS cloudbake_bake)
# Bit-identical noise on every SIMD target and the scalar path: no fused multiply-adds anywhere
# in the noise (noise_simd.cpp is compiled once per target, several of which have FMA).
set_source_files_properties(src/noise.cpp src/noise_simd.cpp src/density.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off")
target_include_directories(cloudbake_bake PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cloudbake_bake
  PUBLIC cloudbake::format cloudbake::common TBB::tbb
  PRIVATE OpenVDB::openvdb PkgConfig::HWY cloudbake_warnings)

add_executable(cloudbake main.cpp)
target_link_libraries(cloudbake PRIVATE cloudbake::bake CLI11::CLI11 cloudbake_warnings)
