# Tests: GoogleTest unit tests and integration tests that run the real executables,
# all under CTest. Each area keeps its own folder.
find_package(GTest REQUIRED)
include(GoogleTest)

# The interpreter with pyopenvdb and numpy (Debian's), not whatever python3 is on PATH.
set(CLOUDBAKE_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with pyopenvdb and numpy")

foreach(area common format vdb bake render robustness crosscheck install)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
# The Python module's tests, when the module is built (CLOUDBAKE_PYTHON_MODULE).
if(TARGET _cloudbake)
  add_subdirectory(python)
endif()
