add_executable(test_common json_test.cpp atomic_output_test.cpp)
target_link_libraries(test_common PRIVATE cloudbake::common GTest::gtest_main)
gtest_discover_tests(test_common)
