# cloudbake::bake — instances and fields, noise, density, baking and VDB output (the files
# are read by cloudbake::format); and the
# `cloudbake` executable (a flag parser over the library).
# OpenVDB's headers are compiled only in baker.cpp and vdb_io.cpp.
add_library(cloudbake_bake STATIC
  src/noise.cpp
  src/variation.cpp
  src/instance.cpp
  src/field.cpp
  src/density.cpp
  src/baker.cpp
  src/vdb_io.cpp
  src/job.cpp
)
add_library(cloudbake::bake ALIAS cloudbake_bake)
set_target_properties(cloudbake_bake PROPERTIES EXPORT_NAME bake)
target_include_directories(cloudbake_bake PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cloudbake_bake
  PUBLIC cloudbake::format cloudbake::common TBB::tbb
  PRIVATE OpenVDB::openvdb $<BUILD_INTERFACE:cloudbake_warnings>)

add_executable(cloudbake main.cpp)
target_link_libraries(cloudbake PRIVATE cloudbake::bake CLI11::CLI11 cloudbake_warnings)
