# The `cloudbake` Python package: `_cloudbake` and `_cloudrender` (pybind11, python/module/) and the thin
# package around it (python/cloudbake/). Built into ${CMAKE_BINARY_DIR}/python/cloudbake/ so
# that PYTHONPATH=build/python imports it; installed Debian's way, under
# PREFIX/lib/python3/dist-packages/cloudbake. Debian's own Python (/usr/bin/python3) is the
# one it is built for: it has pyopenvdb, numpy and OpenImageIO, and Blender 3.4 runs it.

set(CLOUDBAKE_PYTHON_DIR "${CMAKE_BINARY_DIR}/python/cloudbake")

# Two extensions, as there are two executables: _cloudbake (load, bake, Grid: OpenVDB) and
# _cloudrender (render, write_image: cloudbake::render, no OpenVDB), so that rendering a
# file from Python costs cloudrender's start-up, not OpenVDB's as well.
pybind11_add_module(_cloudbake MODULE
  module/module.cpp
  module/errors.cpp
  module/bake.cpp
  module/grid.cpp
  module/watch.cpp
)
target_include_directories(_cloudbake PRIVATE ${PROJECT_SOURCE_DIR}/bake/src)
target_link_libraries(_cloudbake PRIVATE cloudbake::bake cloudbake::vdb OpenVDB::openvdb cloudbake_warnings)
pybind11_add_module(_cloudrender MODULE
  module/render.cpp
  module/errors.cpp
  module/watch.cpp
)
target_link_libraries(_cloudrender PRIVATE cloudbake::render cloudbake_warnings)
set_target_properties(_cloudbake _cloudrender PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${CLOUDBAKE_PYTHON_DIR}")

# The pure-Python part, copied beside the extension whenever a file changes (a dependency of
# the extension, so building _cloudbake alone brings them too).
set(CLOUDBAKE_PYTHON_FILES __init__.py __init__.pyi _errors.py py.typed)
set(_cloudbake_python_copies)
foreach(f IN LISTS CLOUDBAKE_PYTHON_FILES)
  add_custom_command(OUTPUT "${CLOUDBAKE_PYTHON_DIR}/${f}"
    COMMAND ${CMAKE_COMMAND} -E copy "${CMAKE_CURRENT_SOURCE_DIR}/cloudbake/${f}" "${CLOUDBAKE_PYTHON_DIR}/${f}"
    DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cloudbake/${f}")
  list(APPEND _cloudbake_python_copies "${CLOUDBAKE_PYTHON_DIR}/${f}")
endforeach()
add_custom_target(cloudbake_python_files ALL DEPENDS ${_cloudbake_python_copies})
add_dependencies(_cloudbake cloudbake_python_files)
add_dependencies(_cloudrender cloudbake_python_files)
# Building either builds both: the package needs the two.
add_dependencies(_cloudbake _cloudrender)

set(CLOUDBAKE_INSTALL_PYTHONDIR "lib/python3/dist-packages/cloudbake")
install(TARGETS _cloudbake _cloudrender LIBRARY DESTINATION "${CLOUDBAKE_INSTALL_PYTHONDIR}")
list(TRANSFORM CLOUDBAKE_PYTHON_FILES PREPEND "${CMAKE_CURRENT_SOURCE_DIR}/cloudbake/")
install(FILES ${CLOUDBAKE_PYTHON_FILES} DESTINATION "${CLOUDBAKE_INSTALL_PYTHONDIR}")
