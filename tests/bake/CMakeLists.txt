# Bake tests: GoogleTest properties of the library, and integration tests of the executable.
add_executable(test_bake noise_test.cpp simd_test.cpp density_test.cpp variation_test.cpp connected_test.cpp template_test.cpp
                         baker_test.cpp leaf_arena_test.cpp animation_test.cpp tiles_unit_test.cpp vdb_writer_test.cpp mesh_test.cpp)
# connected_test.cpp reads the example templates.
target_compile_definitions(test_bake PRIVATE CLOUDBAKE_EXAMPLES_DIR="${PROJECT_SOURCE_DIR}/examples")
# The tests reach the library's internal headers (bake/src: model/, output/, tiles/).
target_include_directories(test_bake PRIVATE ${PROJECT_SOURCE_DIR}/bake/src)
target_link_libraries(test_bake PRIVATE cloudbake::bake OpenVDB::openvdb GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_bake DISCOVERY_TIMEOUT 60)

# Integration: the real `cloudbake` on the examples, read back with pyopenvdb and vdb_print;
# one unittest method of cli_test.py per test. Determinism across --threads, interruption,
# limits and output faults are robustness.determinism, .interrupt, .limits and .output_faults
# (tests/robustness/).
foreach(case conventions variations half nvdb errors scene stdin simd print_instances)
  add_test(NAME bake_cli_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --examples ${PROJECT_SOURCE_DIR}/examples
                   --version ${PROJECT_VERSION} BakeCli.test_${case})
  set_tests_properties(bake_cli_${case} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
# Tiled bakes: --tile I/N, plan, merge (byte-equal to the single bake; refusals; faults), and
# the same through a real single-host Slurm cluster that the test starts and stops itself.
foreach(case merge_equals_single_bake threads_and_order refused_sets bad_tile_values plan render_tiles_unmerged
             interrupted_tile_leaves_no_file)
  add_test(NAME bake_tiles_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tiles_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender> --examples ${PROJECT_SOURCE_DIR}/examples Tiles.test_${case})
  set_tests_properties(bake_tiles_${case} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
# Levels of detail (--lod N): the mean kept, names and voxel sizes, determinism, tiles and
# merge, bad values; a far render of the levels against the full grid's.
foreach(case levels_keep_the_mean names_and_voxel_sizes deterministic_threads tiles_merge_with_levels bad_values
             far_render_matches_full_grid foreign_levels)
  add_test(NAME bake_lod_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/lod_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender> --examples ${PROJECT_SOURCE_DIR}/examples Lod.test_${case})
  set_tests_properties(bake_lod_${case} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
# Levels read for the view: no level-0 leaf decoded from far away, level 0 only near (and
# only those leaves kept), tiles with levels as the merged file.
foreach(case far_view_decodes_no_level0_leaf near_and_far_decodes_level0_only_near level0_kept_only_where_sampled
             tiles_with_levels_equal_merged cloud_boxes_are_the_instances_at_every_skip_level
             tiles_whose_coarse_voxels_straddle_the_cuts foreign_levels_take_kappa_from_the_whole_grid
             large_tiles_joined_as_merged)
  add_test(NAME bake_lod_read_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/lod_read_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender> --examples ${PROJECT_SOURCE_DIR}/examples LodRead.test_${case})
  set_tests_properties(bake_lod_read_${case} PROPERTIES SKIP_RETURN_CODE 77)
endforeach()
add_test(NAME bake_tiles_slurm
         COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/slurm_tiles_test.py
                 --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
                 --examples ${PROJECT_SOURCE_DIR}/examples --slurm-local ${PROJECT_SOURCE_DIR}/scripts/slurm-local.sh)
# Its own cluster (folder and ports): never two at once, and never beside a user's on 6817.
set_tests_properties(bake_tiles_slurm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)

# Skies from a weather map (tests/bake/weather_test.py): coverage seen from above against the
# map over regions of a tenth of the area, none over 0, the fBm pattern's mean, determinism,
# the type channel.
foreach(case coverage_follows_gradient coverage_follows_island procedural_coverage deterministic type_channel_selects_templates)
  add_test(NAME bake_weather_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/weather_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --examples ${PROJECT_SOURCE_DIR}/examples Weather.test_${case})
endforeach()

add_test(NAME bake_examples_match_schemas
         COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/schema_test.py
                 ${PROJECT_SOURCE_DIR}/schema ${PROJECT_SOURCE_DIR}/examples)

# Benchmark peer for tests/bench/bake (built with the tests, not run by ctest).
add_executable(bench_bake_dense ${PROJECT_SOURCE_DIR}/tests/bench/bake_dense.cpp)
target_link_libraries(bench_bake_dense PRIVATE cloudbake::bake cloudbake_warnings)

# The .vdb write, cloudbake's writer against OpenVDB's io::Stream and io::File (not run by ctest).
add_executable(bench_vdb_write ${PROJECT_SOURCE_DIR}/tests/bench/vdb_write_bench.cpp)
target_include_directories(bench_vdb_write PRIVATE ${PROJECT_SOURCE_DIR}/bake/src)
target_link_libraries(bench_vdb_write PRIVATE cloudbake::bake OpenVDB::openvdb cloudbake_warnings)

# Micro-benchmark of Turbulence per sample, scalar and each SIMD target (the floor that
# tests/bench/bake compares the bake against); Google Benchmark, not run by ctest.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(bench_noise ${PROJECT_SOURCE_DIR}/tests/bench/noise_bench.cpp)
  target_link_libraries(bench_noise PRIVATE cloudbake::bake benchmark::benchmark cloudbake_warnings)
endif()

# Animation: sequences of the real `cloudbake` read back with pyopenvdb — drift,
# coherence, growth, determinism, file names, errors, interruption; cloudrender on a sequence;
# the velocity grid (wind, growth, the shell beyond the density, scene instances, --no-velocity, .nvdb,
# cloudrender).
foreach(case drift coherence growth determinism files scene errors output_fault interrupt render
             velocity_wind velocity_growth velocity_shell velocity_options)
  add_test(NAME bake_animation_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/animation_cli_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender> Animation.test_${case})
  set_tests_properties(bake_animation_${case} PROPERTIES LABELS animation)
endforeach()

# Meshes as macrostructure: the real `cloudbake` on mesh templates (the torus inside its
# analytic shape, a mixed template, determinism, bad meshes, printouts, scenes and tiles).
foreach(case torus_inside_and_mixed_covers_every_shape same_bytes_for_any_thread_count
             bad_meshes_exit_3_naming_the_file_and_write_nothing mesh_too_large_for_the_voxel_size_is_refused
             print_input_and_instances scene_and_tiles animated_mesh_moves_with_the_wind)
  add_test(NAME bake_mesh_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/mesh_cli_test.py
                   --cloudbake $<TARGET_FILE:cloudbake> --examples ${PROJECT_SOURCE_DIR}/examples MeshCli.test_${case})
endforeach()
