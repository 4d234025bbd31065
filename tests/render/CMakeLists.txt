# Renderer tests: analytic unit tests, and integration tests that run the
# real cloudrender (and cloudbake, vdb_tool, Blender, POV-Ray) on real files.
# One source file per renderer concept (as pbrt-v4 keeps film_test.cpp beside film.cpp),
# one executable; render_test_util.h holds the grid builders they share.
add_executable(test_render
  marcher_test.cpp    # Opacity, Render: render/src/integrators/
  light_test.cpp      # LightPass, CastShadows, Clouds: render/src/light/ and the light in integrators/marcher.cpp
  shading_test.cpp    # Hermite, BaseShadow, Shading: render/src/integrators/shading.cpp
  camera_test.cpp     # Camera: render/src/image/camera.cpp
  scene_test.cpp      # Scene: render/src/jobs/scene.cpp
  image_io_test.cpp   # ImageIo: render/src/image/image_io.cpp
  ocean_test.cpp      # OceanSpectrum, OceanSurface, OceanShading: render/src/ocean/ocean.cpp
  reader_test.cpp)    # Reader: cloudbake::vdb through render/src/volume/grid_io.cpp
# The tests build grids with OpenVDB and write them to files for the renderer's own reader.
target_link_libraries(test_render PRIVATE cloudbake::render OpenVDB::openvdb GTest::gtest_main cloudbake_warnings
  ${CLOUDBAKE_KISSFFT_LIBRARY})
# ocean_test.cpp takes the heights' periodogram with KissFFT (float), as the synthesis does.
target_include_directories(test_render PRIVATE ${CLOUDBAKE_KISSFFT_INCLUDE_DIR})
target_compile_definitions(test_render PRIVATE kiss_fft_scalar=float)
gtest_discover_tests(test_render DISCOVERY_TIMEOUT 60)

set(render_cli ${CMAKE_CURRENT_SOURCE_DIR}/render_cli_test.py)
set(render_cli_args --cloudrender $<TARGET_FILE:cloudrender> --examples ${CMAKE_SOURCE_DIR}/examples
    --golden ${CMAKE_CURRENT_SOURCE_DIR}/golden)
if(TARGET cloudbake)
  list(APPEND render_cli_args --cloudbake $<TARGET_FILE:cloudbake>)
endif()
# Byte-identical output across --threads is robustness.determinism (tests/robustness/); the sea
# with cast shadows across --threads is ocean_cli.threads.
# One unittest method per test; SkipTest (a tool missing) exits 77. Grids other tools write
# (render_foreign_test.py), then the rest (render_cli_test.py).
foreach(case odd_transforms vdb_tool_sphere smoke_cache nanovdb foreign_kappa versions)
  add_test(NAME render_cli.${case} COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/render_foreign_test.py
    ${render_cli_args} ForeignGrids.test_${case})
  set_tests_properties(render_cli.${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS render)
endforeach()
foreach(case golden antialiasing sky_banding exr errors regressions examples pov export_light export_light_errors)
  add_test(NAME render_cli.${case} COMMAND ${CLOUDBAKE_PYTHON} ${render_cli} ${render_cli_args} RenderCli.test_${case})
  set_tests_properties(render_cli.${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS render)
endforeach()
# The golden case reads PNGs committed under golden/; cases that bake need cloudbake built.

# Motion blur (--shutter) from a baked drifting cloud's velocity grid: the smear along the wind,
# its extent, a still cloud unchanged, 1 vs 2 threads, the refusals. A few seconds each.
if(TARGET cloudbake)
  foreach(case smear extent still threads refused)
    add_test(NAME motion_blur.${case}
             COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/motion_blur_test.py --cloudrender $<TARGET_FILE:cloudrender>
                     --cloudbake $<TARGET_FILE:cloudbake> MotionBlur.test_${case})
    set_tests_properties(motion_blur.${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS render)
  endforeach()
endif()

# The sea: the real cloudrender on pyopenvdb clouds over the ocean.
set(ocean_cli_args --cloudrender $<TARGET_FILE:cloudrender>)
if(TARGET cloudbake)
  list(APPEND ocean_cli_args --cloudbake $<TARGET_FILE:cloudbake>)
endif()
foreach(case mirror grazing threads shadow underwater ocean_flag pov blender thesis_figures bad_keys memory_limit)
  add_test(NAME ocean_cli.${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/ocean_cli_test.py ${ocean_cli_args} OceanCli.test_${case})
  set_tests_properties(ocean_cli.${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS render)
endforeach()

# The physical model (--lighting physical) against converged path-traced references stored
# small under physical_refs/ (physical_matrix.py: mean luminance within +-10 %, per-pixel
# correlation >= 0.9), one test per case of the matrix; the first also checks that the
# image is the same for 1 and 2 threads. The cases from towering_k05_side on were added
# after the method's constants were fixed (held out), those from mediocris_s7_k05_side on
# before the forward peak and thin edges were worked on; the script's XFAIL list names those
# it does not meet yet, which still run and fail if they come inside the bounds.
if(TARGET cloudbake)
  foreach(case cube_t2_top_dim slab_t1_top_dim cube_t20_side_blue cube_t200_behind_dim cube_t10_skyonly
               congestus_k01_blue congestus_k05_behind congestus_k05_backlit congestus_k1_side
               mediocris_k2_top humilis_k002_blue field_humilis_k02
               towering_k05_side cumulonimbus_k02_top stratocumulus_k02_below fractus_k05_lowsun
               field_congestus_k03 figure_4_3_k05 congestus_k1_silver slab_t1_below_dim cube_t20_black_sun
               cube_t20_u05_side cube_t10_u09_backlit cube_t10_albedo09
               mediocris_s7_k05_side humilis_k2_side congestus_k002_top field_humilis_s3_overhead
               slab_t10_skyonly_below field_humilis_backlit10 cube_t20_albedo099_u06)
    add_test(NAME physical_matrix.${case}
             COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/physical_matrix.py --cloudbake $<TARGET_FILE:cloudbake>
                     --cloudrender $<TARGET_FILE:cloudrender> --examples ${CMAKE_SOURCE_DIR}/examples
                     --work ${CMAKE_CURRENT_BINARY_DIR}/physical_matrix --cases ${case})
    set_tests_properties(physical_matrix.${case} PROPERTIES TIMEOUT 300 LABELS render)
  endforeach()
  set_tests_properties(physical_matrix.cube_t2_top_dim PROPERTIES ENVIRONMENT CLOUDBAKE_PHYSICAL_THREADS_CHECK=1)
endif()
# The reference path tracer's units (private headers of render/src).
add_executable(test_reference reference_test.cpp reference_slab_test.cpp)
target_include_directories(test_reference PRIVATE ${PROJECT_SOURCE_DIR}/render/src)
target_link_libraries(test_reference PRIVATE cloudbake::render OpenVDB::openvdb GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_reference DISCOVERY_TIMEOUT 60 PROPERTIES LABELS "render;reference")
# Motion blur's units (private headers of render/src): the velocity field, the advected lookup.
add_executable(test_motion motion_test.cpp)
target_include_directories(test_motion PRIVATE ${PROJECT_SOURCE_DIR}/render/src)
target_link_libraries(test_motion PRIVATE cloudbake::render OpenVDB::openvdb GTest::gtest_main cloudbake_warnings)
gtest_discover_tests(test_motion DISCOVERY_TIMEOUT 60 PROPERTIES LABELS render)
