# Run by CTest (tests/install/CMakeLists.txt passes every variable used here).
#   1. cmake --install BUILD_DIR --prefix WORK_DIR/prefix; check the layout.
#   2. Configure consumer/ with CMAKE_PREFIX_PATH=<prefix>, build it, run it.
#   3. Render an .exr with <prefix>/bin/cloudrender; LD_DEBUG=files must show the
#      installed EXR module being loaded, not the build tree's; the same for the VDB
#      writer module of --export-light.
#   4. The Python package, when built: installed under lib/python3/dist-packages, imported
#      from there, bakes.
# WORK_DIR is removed when everything passed (kept for inspection on failure, and removed
# at the start of the next run).
cmake_minimum_required(VERSION 3.20)

set(prefix "${WORK_DIR}/prefix")
set(out "${WORK_DIR}/out")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${out}")

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE stdout ERROR_VARIABLE stderr)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "install test: ${what} failed (${rc}):\n${ARGN}\n--- stdout\n${stdout}\n--- stderr\n${stderr}\n(work dir kept: ${WORK_DIR})")
  endif()
  set(stdout "${stdout}" PARENT_SCOPE)
  set(stderr "${stderr}" PARENT_SCOPE)
endfunction()

function(fail message)
  message(FATAL_ERROR "install test: ${message} (work dir kept: ${WORK_DIR})")
endfunction()

# 1. Install.
run("cmake --install" "${CMAKE_BIN}" --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(f
    "${BINDIR}/cloudbake" "${BINDIR}/cloudrender"
    "${MODULEDIR}/${MODULE_NAME}" "${MODULEDIR}/${VDBOUT_MODULE_NAME}"
    "${LIBDIR}/libcloudbake_common.a" "${LIBDIR}/libcloudbake_format.a"
    "${LIBDIR}/libcloudbake_bake.a" "${LIBDIR}/libcloudbake_render.a"
    "${INCLUDEDIR}/cloudbake/error.h" "${INCLUDEDIR}/cloudbake/format/input.h"
    "${INCLUDEDIR}/cloudbake/bake/baker.h" "${INCLUDEDIR}/cloudbake/render/grid_io.h"
    "${LIBDIR}/cmake/cloudbake/cloudbakeConfig.cmake"
    "${LIBDIR}/cmake/cloudbake/cloudbakeConfigVersion.cmake"
    "${LIBDIR}/cmake/cloudbake/cloudbakeTargets.cmake")
  if(NOT EXISTS "${prefix}/${f}")
    fail("not installed: ${f}")
  endif()
endforeach()
# Nothing of the bake's internals is installed: no second executable, no header that includes
# OpenVDB's (the writer's) or that only the library's own sources use.
foreach(f "${BINDIR}/cloudbake_format_table" "${INCLUDEDIR}/cloudbake/cli.h" "${LIBEXECDIR}/cloudbake"
          "${INCLUDEDIR}/cloudbake/bake/vdb_writer.h" "${INCLUDEDIR}/cloudbake/bake/tiles.h")
  if(EXISTS "${prefix}/${f}")
    fail("installed but should not be: ${f}")
  endif()
endforeach()
# The exported package names no build-tree or source-tree path and no private target.
file(GLOB package_files "${prefix}/${LIBDIR}/cmake/cloudbake/*.cmake")
foreach(f IN LISTS package_files)
  file(READ "${f}" text)
  foreach(bad "${BUILD_DIR}" "${SOURCE_DIR}" "cloudbake_warnings")
    string(FIND "${text}" "${bad}" at)
    if(NOT at EQUAL -1)
      fail("${f} mentions ${bad}")
    endif()
  endforeach()
endforeach()

# 2. The consumer: configure, build, run.
set(configure "${CMAKE_BIN}" -S "${CONSUMER_DIR}" -B "${WORK_DIR}/consumer-build" -G "${GENERATOR}"
  "-DCMAKE_PREFIX_PATH=${prefix}" "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}"
  "-DCMAKE_BUILD_TYPE=${BUILD_TYPE}" "-DCMAKE_CXX_FLAGS=${CXX_FLAGS}" "-DCMAKE_EXE_LINKER_FLAGS=${LINK_FLAGS}")
if(MAKE_PROGRAM)
  list(APPEND configure "-DCMAKE_MAKE_PROGRAM=${MAKE_PROGRAM}")
endif()
if(CXX_LAUNCHER)
  list(APPEND configure "-DCMAKE_CXX_COMPILER_LAUNCHER=${CXX_LAUNCHER}")
endif()
run("configuring the consumer" ${configure})
run("building the consumer" "${CMAKE_BIN}" --build "${WORK_DIR}/consumer-build")
run("running the consumer" "${WORK_DIR}/consumer-build/consumer" "${out}")
message(STATUS "consumer:\n${stdout}")
foreach(line "baked \"consumer puff\": [0-9]+ active voxels" "read [^\n]*puff.vdb: grid density, [0-9]+ active voxels"
             "rendered 48x32: [0-9]+ of 1536 pixels covered" "consumer: ok")
  if(NOT stdout MATCHES "${line}")
    fail("the consumer's output lacks /${line}/")
  endif()
endforeach()
file(READ "${out}/puff.png" magic LIMIT 8 HEX)
if(NOT magic STREQUAL "89504e470d0a1a0a")
  fail("${out}/puff.png is not a PNG (${magic})")
endif()

# 3. The installed programs: cloudbake runs, cloudrender writes an .exr with the
# installed module.
run("installed cloudbake --version" "${prefix}/${BINDIR}/cloudbake" --version)
# A template with a mesh (OpenVDB's meshToVolume) and a .nvdb, by the installed cloudbake.
run("installed cloudbake on a mesh template" "${prefix}/${BINDIR}/cloudbake"
  "${SOURCE_DIR}/examples/torus.json" -o "${out}/torus.vdb" --voxel-size 40 -q)
run("installed cloudbake -o .nvdb" "${prefix}/${BINDIR}/cloudbake"
  "${SOURCE_DIR}/examples/torus.json" -o "${out}/torus.nvdb" --voxel-size 40 -q)
if(NOT EXISTS "${out}/torus.vdb" OR NOT EXISTS "${out}/torus.nvdb")
  fail("the installed cloudbake did not write the torus as .vdb and .nvdb")
endif()
# No installed header includes OpenVDB's: a consumer of cloudbake::bake needs none.
file(GLOB_RECURSE bake_headers "${prefix}/${INCLUDEDIR}/cloudbake/bake/*.h")
foreach(h IN LISTS bake_headers)
  file(STRINGS "${h}" openvdb_includes REGEX "#include <openvdb/")
  if(openvdb_includes)
    fail("${h} includes OpenVDB: ${openvdb_includes}")
  endif()
endforeach()
run("installed cloudrender -o .exr" "${CMAKE_BIN}" -E env LD_DEBUG=files
  "${prefix}/${BINDIR}/cloudrender" "${out}/puff.vdb" -o "${out}/puff.exr" --res 32x24 --quiet)
# "file=PATH [0];  dynamically loaded by" is printed for every path tried; "generating
# link map" only for the one really loaded.
if(NOT stderr MATCHES "file=([^ \t\n]*/${MODULE_NAME}) \\[[0-9]+\\];  generating link map")
  fail("cloudrender loaded no ${MODULE_NAME} (LD_DEBUG=files)")
endif()
set(loaded "${CMAKE_MATCH_1}")
file(REAL_PATH "${loaded}" loaded_real)
file(REAL_PATH "${prefix}/${MODULEDIR}/${MODULE_NAME}" expected_real)
if(NOT loaded_real STREQUAL expected_real)
  fail("the installed cloudrender loaded ${loaded_real}, not ${expected_real}")
endif()
file(READ "${out}/puff.exr" magic LIMIT 4 HEX)
if(NOT magic STREQUAL "762f3101")
  fail("${out}/puff.exr is not an OpenEXR file (${magic})")
endif()
message(STATUS "installed cloudrender loaded ${loaded_real} and wrote ${out}/puff.exr")

run("installed cloudrender --export-light" "${CMAKE_BIN}" -E env LD_DEBUG=files
  "${prefix}/${BINDIR}/cloudrender" "${out}/puff.vdb" --export-light "${out}/puff_light.vdb" --lighting physical --quiet)
if(NOT stderr MATCHES "file=([^ \t\n]*/${VDBOUT_MODULE_NAME}) \\[[0-9]+\\];  generating link map")
  fail("cloudrender --export-light loaded no ${VDBOUT_MODULE_NAME} (LD_DEBUG=files)")
endif()
file(REAL_PATH "${CMAKE_MATCH_1}" loaded_real)
file(REAL_PATH "${prefix}/${MODULEDIR}/${VDBOUT_MODULE_NAME}" expected_real)
if(NOT loaded_real STREQUAL expected_real)
  fail("the installed cloudrender --export-light loaded ${loaded_real}, not ${expected_real}")
endif()
# OpenVDB's magic: the int64 0x56444220 (" BDV") little-endian.
file(READ "${out}/puff_light.vdb" magic LIMIT 8 HEX)
if(NOT magic STREQUAL "2042445600000000")
  fail("${out}/puff_light.vdb is not an OpenVDB file (${magic})")
endif()
message(STATUS "installed cloudrender --export-light loaded ${loaded_real} and wrote ${out}/puff_light.vdb")

# 4. The Python package (when built), in Debian's layout: PREFIX/lib/python3/dist-packages.
if(PYTHON_MODULE_NAME)
  set(pkg "${prefix}/lib/python3/dist-packages/cloudbake")
  foreach(f __init__.py __init__.pyi _errors.py py.typed "${PYTHON_MODULE_NAME}" "${PYTHON_RENDER_MODULE_NAME}")
    if(NOT EXISTS "${pkg}/${f}")
      fail("not installed: lib/python3/dist-packages/cloudbake/${f}")
    endif()
  endforeach()
  run("installed Python package" "${CMAKE_BIN}" -E env "PYTHONPATH=${prefix}/lib/python3/dist-packages" "${PYTHON}" -c
    "import cloudbake, sys\ng = cloudbake.bake(sys.argv[1], voxel_size=80)\nprint(cloudbake.__file__, g.active_voxel_count)"
    "${SOURCE_DIR}/examples/torus.json")
  file(REAL_PATH "${pkg}/__init__.py" expected_real)
  if(NOT stdout MATCHES "^([^ ]*) ([0-9]+)")
    fail("the installed Python package printed: ${stdout}")
  endif()
  file(REAL_PATH "${CMAKE_MATCH_1}" loaded_real)
  if(NOT loaded_real STREQUAL expected_real OR CMAKE_MATCH_2 EQUAL 0)
    fail("import cloudbake found ${loaded_real} (expected ${expected_real}) and baked ${CMAKE_MATCH_2} voxels")
  endif()
  message(STATUS "the installed Python package ${loaded_real} baked ${CMAKE_MATCH_2} voxels")
endif()

file(REMOVE_RECURSE "${WORK_DIR}")
