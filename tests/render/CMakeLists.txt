# Renderer tests (issue 3 item 7): analytic unit tests, and integration tests that run the
# real cloudrender (and cloudbake, vdb_tool, Blender, POV-Ray) on real files.
add_executable(test_render render_test.cpp)
target_link_libraries(test_render PRIVATE cloudbake::render GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_render DISCOVERY_TIMEOUT 60)
