# `cmake --install`: the executables, the EXR module, the public headers, the static
# libraries and the CMake package `cloudbake` (find_package(cloudbake) gives
# cloudbake::common, cloudbake::format, cloudbake::vdb, cloudbake::bake, cloudbake::render and the
# modules cloudbake::render_exr and cloudbake::render_vdbout). Layout under the prefix (GNUInstallDirs):
#   bin/cloudbake, bin/cloudrender
#   include/cloudbake/...                        the headers of common, format, vdb, bake, render
#   lib/libcloudbake_{common,format,vdb,bake,render}.a
#   lib/cloudbake/libcloudbake_render_exr.so    dlopened by cloudrender (render/src/image/image_io.cpp)
#   lib/cloudbake/libcloudbake_render_vdbout.so dlopened by cloudrender --export-light (render/src/light/light_export.cpp)
#   lib/cloudbake/libcloudbake_bake_map.so      dlopened by cloudbake for a weather map (bake/src/weather/map.cpp)
#   lib/cmake/cloudbake/                         cloudbakeConfig.cmake, version, targets
#   share/doc/cloudbake/                         LICENSE, README.md
include(CMakePackageConfigHelpers)

set(CLOUDBAKE_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/cloudbake")

install(TARGETS cloudbake cloudrender
  RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")

install(TARGETS cloudbake_common cloudbake_format cloudbake_vdb cloudbake_bake cloudbake_render
  EXPORT cloudbakeTargets
  ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}")
install(TARGETS cloudbake_render_exr cloudbake_render_vdbout cloudbake_bake_map
  EXPORT cloudbakeTargets
  LIBRARY DESTINATION "${CLOUDBAKE_INSTALL_MODULEDIR}")

# cloudbake/cli.h is left out: the executables' CLI11 glue, not part of the libraries. The
# bake's internal headers live under bake/src, so only its public ones are installed.
install(DIRECTORY
    "${PROJECT_SOURCE_DIR}/common/include/"
    "${PROJECT_SOURCE_DIR}/format/include/"
    "${PROJECT_SOURCE_DIR}/vdb/include/"
    "${PROJECT_SOURCE_DIR}/bake/include/"
    "${PROJECT_SOURCE_DIR}/render/include/"
  DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}"
  FILES_MATCHING PATTERN "*.h"
  PATTERN "cli.h" EXCLUDE)

install(EXPORT cloudbakeTargets
  NAMESPACE cloudbake::
  FILE cloudbakeTargets.cmake
  DESTINATION "${CLOUDBAKE_INSTALL_CMAKEDIR}")

configure_package_config_file(
  "${PROJECT_SOURCE_DIR}/cmake/cloudbakeConfig.cmake.in"
  "${PROJECT_BINARY_DIR}/cloudbakeConfig.cmake"
  INSTALL_DESTINATION "${CLOUDBAKE_INSTALL_CMAKEDIR}")
# 0.x: a minor version may break the API.
write_basic_package_version_file(
  "${PROJECT_BINARY_DIR}/cloudbakeConfigVersion.cmake"
  VERSION "${PROJECT_VERSION}"
  COMPATIBILITY SameMinorVersion)
install(FILES
    "${PROJECT_BINARY_DIR}/cloudbakeConfig.cmake"
    "${PROJECT_BINARY_DIR}/cloudbakeConfigVersion.cmake"
    "${PROJECT_SOURCE_DIR}/cmake/cloudbakeOpenVDBModulePath.cmake"
  DESTINATION "${CLOUDBAKE_INSTALL_CMAKEDIR}")

install(FILES "${PROJECT_SOURCE_DIR}/LICENSE" "${PROJECT_SOURCE_DIR}/README.md"
  DESTINATION "${CMAKE_INSTALL_DOCDIR}")
