# install.consumer: `cmake --install` this build tree into a temporary prefix, build the
# program in consumer/ against it with find_package(cloudbake), run it, and render an
# .exr with the installed cloudrender (which must load the installed EXR module), and export
# light grids (the installed VDB writer module).
# The consumer is compiled like this tree (compiler, build type, flags, sanitizers).
get_directory_property(_cloudbake_compile_options COMPILE_OPTIONS)
get_directory_property(_cloudbake_link_options LINK_OPTIONS)
string(JOIN " " _cloudbake_consumer_cxx_flags ${CMAKE_CXX_FLAGS} ${_cloudbake_compile_options})
string(JOIN " " _cloudbake_consumer_link_flags ${CMAKE_EXE_LINKER_FLAGS} ${_cloudbake_link_options})
# The Python package, when it is built: imported from the prefix and asked to bake.
set(_cloudbake_python_args)
if(TARGET _cloudbake)
  set(_cloudbake_python_args "-DPYTHON=${CLOUDBAKE_PYTHON}" "-DPYTHON_MODULE_NAME=$<TARGET_FILE_NAME:_cloudbake>"
      "-DPYTHON_RENDER_MODULE_NAME=$<TARGET_FILE_NAME:_cloudrender>")
endif()

add_test(NAME install.consumer
  COMMAND ${CMAKE_COMMAND}
    "-DCMAKE_BIN=${CMAKE_COMMAND}"
    "-DBUILD_DIR=${PROJECT_BINARY_DIR}"
    "-DSOURCE_DIR=${PROJECT_SOURCE_DIR}"
    "-DCONSUMER_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer"
    "-DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/work"
    "-DGENERATOR=${CMAKE_GENERATOR}"
    "-DMAKE_PROGRAM=${CMAKE_MAKE_PROGRAM}"
    "-DCXX_COMPILER=${CMAKE_CXX_COMPILER}"
    "-DCXX_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}"
    "-DBUILD_TYPE=${CMAKE_BUILD_TYPE}"
    "-DCXX_FLAGS=${_cloudbake_consumer_cxx_flags}"
    "-DLINK_FLAGS=${_cloudbake_consumer_link_flags}"
    "-DBINDIR=${CMAKE_INSTALL_BINDIR}"
    "-DLIBEXECDIR=${CMAKE_INSTALL_LIBEXECDIR}"
    "-DLIBDIR=${CMAKE_INSTALL_LIBDIR}"
    "-DINCLUDEDIR=${CMAKE_INSTALL_INCLUDEDIR}"
    "-DMODULEDIR=${CLOUDBAKE_INSTALL_MODULEDIR}"
    "-DMODULE_NAME=$<TARGET_FILE_NAME:cloudbake_render_exr>"
    "-DVDBOUT_MODULE_NAME=$<TARGET_FILE_NAME:cloudbake_render_vdbout>"
    ${_cloudbake_python_args}
    -P "${CMAKE_CURRENT_SOURCE_DIR}/install_test.cmake")
set_tests_properties(install.consumer PROPERTIES LABELS install TIMEOUT 900)
