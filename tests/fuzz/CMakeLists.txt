# libFuzzer targets. Configure with clang and both options:
#   CC=clang CXX=clang++ cmake -G Ninja -B build-fuzz -DCLOUDBAKE_FUZZ=ON -DCLOUDBAKE_SANITIZE=ON
#   ninja -C build-fuzz fuzz_json fuzz_input fuzz_mesh fuzz_vdb
# .ci/sanitize.sh does this and runs each target for a bounded time on tests/fuzz/corpus/.
# The same sources are built without libFuzzer in the normal build (tests/robustness/)
# and replayed over corpus/ and regressions/ by CTest.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CLOUDBAKE_FUZZ needs clang (libFuzzer): CC=clang CXX=clang++ cmake ... -DCLOUDBAKE_FUZZ=ON")
endif()

# Our libraries get coverage instrumentation (fuzzer-no-link) so libFuzzer sees their
# branches; address+undefined come from CLOUDBAKE_SANITIZE, or are added here.
foreach(lib cloudbake::common cloudbake::format cloudbake::vdb cloudbake::bake cloudbake::render)
  if(NOT TARGET ${lib})
    continue()
  endif()
  get_target_property(real ${lib} ALIASED_TARGET)
  if(NOT real)
    set(real ${lib})
  endif()
  get_target_property(type ${real} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    continue()
  endif()
  target_compile_options(${real} PRIVATE -fsanitize=fuzzer-no-link)
  if(NOT CLOUDBAKE_SANITIZE)
    target_compile_options(${real} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
    target_link_options(${real} INTERFACE -fsanitize=address,undefined)
  endif()
endforeach()

function(cloudbake_add_fuzzer name)
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined -fno-omit-frame-pointer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE cloudbake_warnings)
endfunction()

cloudbake_add_fuzzer(fuzz_json fuzz_json.cpp)
target_link_libraries(fuzz_json PRIVATE cloudbake::common)

cloudbake_add_fuzzer(fuzz_mesh fuzz_mesh.cpp)
target_link_libraries(fuzz_mesh PRIVATE cloudbake::format cloudbake::common)

if(TARGET cloudbake::bake)
  cloudbake_add_fuzzer(fuzz_input fuzz_input.cpp)
  target_link_libraries(fuzz_input PRIVATE cloudbake::bake cloudbake::common)
endif()

if(TARGET cloudbake::render)
  cloudbake_add_fuzzer(fuzz_vdb fuzz_vdb.cpp)
  target_link_libraries(fuzz_vdb PRIVATE cloudbake::render cloudbake::vdb cloudbake::common)
endif()
