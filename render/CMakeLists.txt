# cloudbake::render — the fog-volume renderer (ontogenetic shading, Taxén 1999 §3.2.2)
# and the POV-Ray export; `cloudrender` is its command-line parser.
# cloudbake::render does not use OpenVDB: cloudbake::vdb (vdb/) reads the files, so
# cloudrender does not pay libopenvdb's start-up.
find_package(ZLIB REQUIRED)
# zlib deflates the PNGs.
# KissFFT (libkissfft-dev, BSD-3-Clause; float build): the ocean's spectral synthesis
# (src/ocean/ocean.cpp). Found as a plain header and library, as Highway is in bake/.
find_path(CLOUDBAKE_KISSFFT_INCLUDE_DIR kiss_fftnd.h PATH_SUFFIXES kissfft REQUIRED)
find_library(CLOUDBAKE_KISSFFT_LIBRARY NAMES kissfft-float REQUIRED)
# Debian's OpenImageIO::OpenImageIO target lists /usr/include/opencv4 (absent unless
# libopencv-dev is installed) in its include path, which CMake refuses; link the library
# files directly instead.
find_library(CLOUDBAKE_OIIO_LIBRARY NAMES OpenImageIO REQUIRED)
find_library(CLOUDBAKE_OIIO_UTIL_LIBRARY NAMES OpenImageIO_Util REQUIRED)

# The EXR writer (OpenImageIO) is a module loaded on demand: OIIO's dependency tree costs
# more start-up time than a whole render (see src/image/exr_plugin.cpp).
add_library(cloudbake_render_exr MODULE src/image/exr_plugin.cpp)
set_target_properties(cloudbake_render_exr PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(cloudbake_render_exr PRIVATE ${CLOUDBAKE_OIIO_LIBRARY} ${CLOUDBAKE_OIIO_UTIL_LIBRARY} cloudbake_warnings)
# The OpenVDB module, for the same reason: cloudrender reads VDBs with cloudbake::vdb and does
# not link libopenvdb. It writes --export-light's grids (src/light/vdbout_plugin.cpp) and reads
# the velocity grid of --shutter (src/volume/velocity_plugin.cpp: vdb/ decodes float grids only).
add_library(cloudbake_render_vdbout MODULE src/light/vdbout_plugin.cpp src/volume/velocity_plugin.cpp)
set_target_properties(cloudbake_render_vdbout PROPERTIES PREFIX "lib" LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(cloudbake_render_vdbout PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(cloudbake_render_vdbout PRIVATE OpenVDB::openvdb cloudbake_warnings)

add_library(cloudbake_render STATIC
  # volume/: the grid to render (cloudbake::vdb decodes it), its zero stencils
  src/volume/grid_io.cpp
  src/volume/fog_tree.cpp
  src/volume/majorant_grid.cpp
  src/volume/lod_levels.cpp
  src/volume/velocity_field.cpp
  # integrators/: eye rays through the tree, the image loop, shading
  src/integrators/phase.cpp
  src/integrators/marcher.cpp
  src/integrators/sample_estimate.cpp
  src/integrators/antialiasing.cpp
  src/integrators/render_image.cpp
  src/integrators/shading.cpp
  # the reference path tracer (--lighting reference)
  src/integrators/volume_path.cpp
  src/integrators/reference_render.cpp
  # light/: the light passes and cloud boxes
  src/light/light.cpp
  src/light/scatter_field.cpp
  src/light/scatter_lattice.cpp
  src/light/photon_sources.cpp
  src/light/photon_trace.cpp
  src/light/light_export.cpp
  # ocean/: the sea
  src/ocean/ocean.cpp
  # image/: camera, exposure, dithering, PNG/EXR output
  src/image/camera.cpp
  src/image/exposure.cpp
  src/image/dither.cpp
  src/image/image_io.cpp
  src/image/modules.cpp
  # jobs/: one cloudrender run, the scene, the POV-Ray export
  src/jobs/scene.cpp
  src/jobs/pov_export.cpp
  src/jobs/job.cpp
)
add_library(cloudbake::render ALIAS cloudbake_render)
add_dependencies(cloudbake_render cloudbake_render_exr cloudbake_render_vdbout)
target_compile_definitions(cloudbake_render PRIVATE
  CLOUDBAKE_RENDER_EXR_MODULE="$<TARGET_FILE:cloudbake_render_exr>"
  CLOUDBAKE_RENDER_VDBOUT_MODULE="$<TARGET_FILE:cloudbake_render_vdbout>")
target_include_directories(cloudbake_render PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cloudbake_render
  PUBLIC cloudbake::vdb cloudbake::format cloudbake::common TBB::tbb
  PRIVATE ZLIB::ZLIB ${CLOUDBAKE_KISSFFT_LIBRARY} ${CMAKE_DL_LIBS} $<BUILD_INTERFACE:cloudbake_warnings>)
# kiss_fft.h picks its scalar type from this macro; Debian's library is the float build.
target_compile_definitions(cloudbake_render PRIVATE kiss_fft_scalar=float)
target_include_directories(cloudbake_render PRIVATE ${CLOUDBAKE_KISSFFT_INCLUDE_DIR})
# Internal headers sit beside their sources, included by their path under src/.
target_include_directories(cloudbake_render PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)

add_executable(cloudrender main.cpp)
target_link_libraries(cloudrender PRIVATE cloudbake::render CLI11::CLI11 cloudbake_warnings)

# Install and export (cmake/cloudbakeInstall.cmake). The EXR module is looked up relative
# to the running executable first (bin/ → lib/cloudbake/ when installed), then in the build
# tree (CLOUDBAKE_RENDER_EXR_MODULE above), then at its install path (programs that link
# the installed cloudbake::render).
set_target_properties(cloudbake_render PROPERTIES EXPORT_NAME render)
set_target_properties(cloudbake_render_exr PROPERTIES EXPORT_NAME render_exr)
set_target_properties(cloudbake_render_vdbout PROPERTIES EXPORT_NAME render_vdbout)
cmake_path(ABSOLUTE_PATH CLOUDBAKE_INSTALL_MODULEDIR BASE_DIRECTORY "${CMAKE_INSTALL_PREFIX}"
  OUTPUT_VARIABLE _cloudbake_module_dir)
file(RELATIVE_PATH _cloudbake_bin_to_module "${CMAKE_INSTALL_FULL_BINDIR}" "${_cloudbake_module_dir}")
target_compile_definitions(cloudbake_render PRIVATE
  CLOUDBAKE_RENDER_EXR_MODULE_FROM_BIN="${_cloudbake_bin_to_module}/$<TARGET_FILE_NAME:cloudbake_render_exr>"
  CLOUDBAKE_RENDER_EXR_MODULE_INSTALLED="${_cloudbake_module_dir}/$<TARGET_FILE_NAME:cloudbake_render_exr>"
  CLOUDBAKE_RENDER_VDBOUT_MODULE_FROM_BIN="${_cloudbake_bin_to_module}/$<TARGET_FILE_NAME:cloudbake_render_vdbout>"
  CLOUDBAKE_RENDER_VDBOUT_MODULE_INSTALLED="${_cloudbake_module_dir}/$<TARGET_FILE_NAME:cloudbake_render_vdbout>")
