# cloudbake::render — the fog-volume renderer (ontogenetic shading, Taxén 1999 §3.2.2)
# and the POV-Ray export; `cloudrender` is its command-line parser.
# OpenVDB headers are confined to grid_io.cpp, marcher.cpp and pov_export.cpp (slow to compile).
# Debian's OpenImageIO::OpenImageIO target lists /usr/include/opencv4 (absent unless
# libopencv-dev is installed) in its include path, which CMake refuses; link the library
# files directly instead.
find_library(CLOUDBAKE_OIIO_LIBRARY NAMES OpenImageIO REQUIRED)
find_library(CLOUDBAKE_OIIO_UTIL_LIBRARY NAMES OpenImageIO_Util REQUIRED)

add_library(cloudbake_render STATIC
  src/grid_io.cpp
  src/camera.cpp
  src/marcher.cpp
  src/shading.cpp
  src/scene.cpp
  src/image_io.cpp
  src/pov_export.cpp
)
add_library(cloudbake::render ALIAS cloudbake_render)
target_include_directories(cloudbake_render PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cloudbake_render
  PUBLIC cloudbake::common OpenVDB::openvdb TBB::tbb
  PRIVATE ${CLOUDBAKE_OIIO_LIBRARY} ${CLOUDBAKE_OIIO_UTIL_LIBRARY} cloudbake_warnings)

add_executable(cloudrender main.cpp)
target_link_libraries(cloudrender PRIVATE cloudbake::render CLI11::CLI11 cloudbake_warnings)
