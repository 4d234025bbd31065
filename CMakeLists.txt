cmake_minimum_required(VERSION 3.20)
project(cloudbake VERSION 0.1.0 LANGUAGES CXX)

# Conventions shared by every target: C++17, y-up world, vertex-centred voxels
# (OpenVDB's convention: voxel (i,j,k) sits at index position (i,j,k)).
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(CLOUDBAKE_BUILD_TESTS "Build the unit and integration tests" ON)
option(CLOUDBAKE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CLOUDBAKE_FUZZ "Build the libFuzzer targets (needs clang)" OFF)

include(GNUInstallDirs)
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
  list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
endif()
# OpenVDB ships Find modules only (Debian: /usr/lib/<multiarch>/cmake/OpenVDB).
include(cloudbakeOpenVDBModulePath)
if(NOT CLOUDBAKE_OPENVDB_MODULE_DIR)
  message(FATAL_ERROR "FindOpenVDB.cmake not found (Debian: libopenvdb-dev); "
    "set CLOUDBAKE_OPENVDB_MODULE_DIR to the folder that holds it")
endif()

find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(OpenImageIO REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)

# Warnings live on an interface target, not in global flags.
add_library(cloudbake_warnings INTERFACE)
target_compile_options(cloudbake_warnings INTERFACE -Wall -Wextra -Wno-deprecated-declarations)

if(CLOUDBAKE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CLOUDBAKE_VERSION_STRING "${PROJECT_VERSION}")
# The EXR writer module's install folder (cloudrender finds it relative to its own binary).
set(CLOUDBAKE_INSTALL_MODULEDIR "${CMAKE_INSTALL_LIBDIR}/cloudbake")

add_subdirectory(common)
add_subdirectory(format)
add_subdirectory(vdb)
add_subdirectory(bake)
add_subdirectory(render)

# The Python module (`import cloudbake`, python/): on when pybind11 and Python's headers are
# found. Debian's /usr/bin/python3 is preferred over the first python3 on PATH, which need
# not be the one pyopenvdb, numpy and Blender use.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
find_package(pybind11 CONFIG QUIET)
set(CLOUDBAKE_PYTHON_DEFAULT OFF)
# Not under the sanitizers: an instrumented extension cannot load into an uninstrumented
# interpreter.
if(Python3_FOUND AND pybind11_FOUND AND NOT CLOUDBAKE_SANITIZE)
  set(CLOUDBAKE_PYTHON_DEFAULT ON)
endif()
option(CLOUDBAKE_PYTHON_MODULE "Build the Python module cloudbake (pybind11)" ${CLOUDBAKE_PYTHON_DEFAULT})
if(CLOUDBAKE_PYTHON_MODULE)
  add_subdirectory(python)
endif()

if(CLOUDBAKE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(CLOUDBAKE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

include(cloudbakeInstall)
