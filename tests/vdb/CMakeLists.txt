# cloudbake::vdb's own tests: its layers on their own (private headers from vdb/src), the
# half-float codec against Imath, and the file versions and grid types OpenVDB 10 cannot
# write (225, half grids), built from what OpenVDB writes.
add_executable(test_vdb_layers layers_test.cpp)
target_include_directories(test_vdb_layers PRIVATE ${PROJECT_SOURCE_DIR}/vdb/src)
target_link_libraries(test_vdb_layers PRIVATE cloudbake::vdb GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_vdb_layers DISCOVERY_TIMEOUT 60)

find_package(Imath CONFIG REQUIRED)  # libimath-dev, a dependency of libopenvdb-dev
add_executable(test_vdb_half half_test.cpp)
target_link_libraries(test_vdb_half PRIVATE cloudbake::vdb Imath::Imath GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_vdb_half DISCOVERY_TIMEOUT 60)

add_executable(test_vdb_versions versions_test.cpp)
target_link_libraries(test_vdb_versions PRIVATE cloudbake::vdb OpenVDB::openvdb GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_vdb_versions DISCOVERY_TIMEOUT 60)
