# The Python module (`import cloudbake`, python/): pytest files run by Debian's Python with
# the built package first on PYTHONPATH, compared against the executables. One CTest case
# per file, each a few seconds.
set(PY_TEST_ENV
  "PYTHONPATH=${CMAKE_BINARY_DIR}/python"
  "CLOUDBAKE_EXE=$<TARGET_FILE:cloudbake>"
  "CLOUDRENDER_EXE=$<TARGET_FILE:cloudrender>"
  "PYTHONDONTWRITEBYTECODE=1")
foreach(part bytes errors render interrupt levels memory)
  add_test(NAME python.${part}
           COMMAND ${CLOUDBAKE_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/test_${part}.py
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python.${part} PROPERTIES ENVIRONMENT "${PY_TEST_ENV}" LABELS "python" TIMEOUT 120)
endforeach()
