# Find the folder of OpenVDB's FindOpenVDB.cmake and append it to CMAKE_MODULE_PATH.
#
# OpenVDB installs no CMake package config, only Find modules: Debian puts them in
# /usr/lib/<multiarch>/cmake/OpenVDB, an upstream install in <prefix>/lib/cmake/OpenVDB.
# Used by the build (CMakeLists.txt) and by the installed cloudbakeConfig.cmake, so both
# find OpenVDB, and TBB through the same FindTBB.cmake, the same way.
# Override: -DCLOUDBAKE_OPENVDB_MODULE_DIR=<folder holding FindOpenVDB.cmake>.

set(_cloudbake_openvdb_dirs)
foreach(_cloudbake_prefix IN LISTS OpenVDB_ROOT CMAKE_PREFIX_PATH CMAKE_INSTALL_PREFIX CMAKE_SYSTEM_PREFIX_PATH)
  if(CMAKE_LIBRARY_ARCHITECTURE)
    list(APPEND _cloudbake_openvdb_dirs "${_cloudbake_prefix}/lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB")
  endif()
  list(APPEND _cloudbake_openvdb_dirs "${_cloudbake_prefix}/lib/cmake/OpenVDB" "${_cloudbake_prefix}/lib64/cmake/OpenVDB")
endforeach()
if(DEFINED ENV{OpenVDB_ROOT})
  list(PREPEND _cloudbake_openvdb_dirs "$ENV{OpenVDB_ROOT}/lib/cmake/OpenVDB")
endif()

find_path(CLOUDBAKE_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATHS ${_cloudbake_openvdb_dirs} ${CLOUDBAKE_OPENVDB_MODULE_DIR_HINT}
  NO_DEFAULT_PATH
  DOC "Folder holding OpenVDB's FindOpenVDB.cmake")
unset(_cloudbake_openvdb_dirs)
unset(_cloudbake_prefix)

if(CLOUDBAKE_OPENVDB_MODULE_DIR)
  list(APPEND CMAKE_MODULE_PATH "${CLOUDBAKE_OPENVDB_MODULE_DIR}")
endif()
