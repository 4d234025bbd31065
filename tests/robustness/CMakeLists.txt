# Bad input, faults and limits. Integration tests run the real executables
# (passed as $<TARGET_FILE:...>) from /usr/bin/python3 scripts; the fuzz targets'
# entry points are replayed over their seed corpora and committed crash inputs.
set(ROBUST_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(FUZZ_DIR ${PROJECT_SOURCE_DIR}/tests/fuzz)
set(ROBUST_SANITIZED 0)
if(CLOUDBAKE_SANITIZE)
  set(ROBUST_SANITIZED 1)
endif()

# --- fuzz regressions: the same LLVMFuzzerTestOneInput, a plain main() ---------------
function(robust_fuzz_replay name source)
  add_executable(replay_${name} ${FUZZ_DIR}/${source} ${FUZZ_DIR}/regress_main.cpp)
  target_link_libraries(replay_${name} PRIVATE ${ARGN} cloudbake_warnings)
  add_test(NAME robustness.fuzz_replay.${name}
           COMMAND replay_${name} ${FUZZ_DIR}/regressions/${name} ${FUZZ_DIR}/corpus/${name})
  set_tests_properties(robustness.fuzz_replay.${name} PROPERTIES LABELS "robustness;fuzz" TIMEOUT 300)
endfunction()

robust_fuzz_replay(json fuzz_json.cpp cloudbake::common)
robust_fuzz_replay(mesh fuzz_mesh.cpp cloudbake::format cloudbake::common)
if(TARGET cloudbake::bake AND EXISTS ${FUZZ_DIR}/fuzz_input.cpp)
  robust_fuzz_replay(input fuzz_input.cpp cloudbake::bake cloudbake::common)
endif()
if(TARGET cloudbake::render AND EXISTS ${FUZZ_DIR}/fuzz_vdb.cpp)
  robust_fuzz_replay(vdb fuzz_vdb.cpp cloudbake::render cloudbake::common)
endif()

# --- integration scripts --------------------------------------------------------------
# Each script takes --cloudbake/--cloudrender paths; exit 77 means "skipped" (e.g. no
# way to make a read-only folder), reported by CTest as Skipped with the reason.
function(robust_script name script)
  set(args "")
  if(TARGET cloudbake)
    list(APPEND args --cloudbake $<TARGET_FILE:cloudbake>)
  endif()
  if(TARGET cloudrender)
    list(APPEND args --cloudrender $<TARGET_FILE:cloudrender>)
  endif()
  add_test(NAME robustness.${name}
           COMMAND ${CLOUDBAKE_PYTHON} ${ROBUST_DIR}/${script} ${args}
                   --sanitized ${ROBUST_SANITIZED} ${ARGN})
  set_tests_properties(robustness.${name} PROPERTIES LABELS robustness SKIP_RETURN_CODE 77 TIMEOUT 600)
endfunction()

foreach(t templates limits vdb_input output_faults interrupt numbers determinism)
  if(EXISTS ${ROBUST_DIR}/test_${t}.py)
    robust_script(${t} test_${t}.py)
  endif()
endforeach()
# Bad weather maps and sections (not an image, empty, NaN or out-of-range pixels, a zero
# area, no templates, a spacing that cannot hold the coverage): refused, key named, nothing written.
if(TARGET cloudbake)
  add_test(NAME robustness.weather_input
           COMMAND ${CLOUDBAKE_PYTHON} ${ROBUST_DIR}/test_weather_input.py --cloudbake $<TARGET_FILE:cloudbake>
                   --examples ${PROJECT_SOURCE_DIR}/examples)
  set_tests_properties(robustness.weather_input PROPERTIES LABELS robustness TIMEOUT 300)
endif()
