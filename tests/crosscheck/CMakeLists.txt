# Cross-renderer checks: cloudrender, Blender (Cycles) and POV-Ray must put the
# same cloud on the same pixels; the Blender add-on imports it upright with the right box.
# Blender and POV-Ray come from scripts/install-deps.sh; without one, the tests that
# need it exit 77 and CTest reports them Skipped with the reason (SKIP_RETURN_CODE).
# Every script is a unittest suite run by tests/crosscheck/harness.py.
find_program(CLOUDBAKE_BLENDER blender)
find_program(CLOUDBAKE_POVRAY povray)
if(NOT CLOUDBAKE_BLENDER)
  set(CLOUDBAKE_BLENDER blender)
  message(WARNING "blender not found: the Blender crosscheck tests will be skipped (scripts/install-deps.sh)")
endif()
if(NOT CLOUDBAKE_POVRAY)
  set(CLOUDBAKE_POVRAY povray)
  message(WARNING "povray not found: crosscheck_renderers will be skipped (scripts/install-deps.sh)")
endif()

set(_cc ${CMAKE_CURRENT_SOURCE_DIR})
set(_examples ${PROJECT_SOURCE_DIR}/examples)

# cloudrender --info (the add-on's grid metadata) against pyopenvdb (sample files and a baked cloud).
add_test(NAME crosscheck_grid_info
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_grid_info.py --cloudrender $<TARGET_FILE:cloudrender>
          --cloudbake $<TARGET_FILE:cloudbake> ${_examples}/cumulus_humilis.json
          --work ${CMAKE_CURRENT_BINARY_DIR}/grid_info)

# scene_format.py (the schema-driven scene/template reader): resolve on the examples,
# error messages, and the defaults the add-on and blender_render.py apply in Blender.
add_test(NAME crosscheck_scene_format
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_scene_format.py
          --blender ${CLOUDBAKE_BLENDER} --cloudbake $<TARGET_FILE:cloudbake>
          --work ${CMAKE_CURRENT_BINARY_DIR}/scene_format)

# The add-on inside Blender: operators, sequences, foreign grids, the pure reader,
# the scene operator, and blender_render.py's refusals.
add_test(NAME crosscheck_blender_addon
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_addon.py
          --blender ${CLOUDBAKE_BLENDER} --cloudbake $<TARGET_FILE:cloudbake>
          --template ${_examples}/cumulus_humilis.json
          --work ${CMAKE_CURRENT_BINARY_DIR}/addon)

# A new user's route (the first thing a user does, so it must keep working): the factory start-up scene, the VDB and scene operators, a
# render with the operator's set-up: Cycles, 32 volume bounces, Standard, no denoiser where
# there is none, cube and light removed; the sunlit cloud not darker than the sky.
add_test(NAME crosscheck_scene_render
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_scene_render.py
          --blender ${CLOUDBAKE_BLENDER} --cloudbake $<TARGET_FILE:cloudbake>
          --cloudrender $<TARGET_FILE:cloudrender> --work ${CMAKE_CURRENT_BINARY_DIR}/scene_render)
set_tests_properties(crosscheck_scene_render PROPERTIES TIMEOUT 300 PROCESSORS 2 LABELS crosscheck
  SKIP_RETURN_CODE 77)

# Two baked examples at coarse voxels (a few thousand active voxels each), three views,
# three renderers, pairwise alpha-mask IoU and bounding boxes.
add_test(NAME crosscheck_renderers
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/crosscheck.py
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --blender ${CLOUDBAKE_BLENDER} --povray ${CLOUDBAKE_POVRAY}
          --python-dir ${PROJECT_SOURCE_DIR}/python
          --work ${CMAKE_CURRENT_BINARY_DIR}/renderers
          --case humilis=${_examples}/cumulus_humilis.json@40
          --case congestus=${_examples}/cumulus_congestus.json@50
          --threads 2)
set_tests_properties(crosscheck_renderers PROPERTIES TIMEOUT 300 PROCESSORS 2)
set_tests_properties(crosscheck_grid_info crosscheck_blender_addon crosscheck_scene_format
  PROPERTIES TIMEOUT 180)
set_tests_properties(crosscheck_grid_info crosscheck_blender_addon crosscheck_scene_format
  crosscheck_renderers PROPERTIES LABELS crosscheck SKIP_RETURN_CODE 77)

# Motion blur from the velocity grid: cloudrender --shutter along the wind, Cycles through the
# add-on's import (a still cloud unchanged, the object-motion control, the velocity blur an
# expected failure on the bake's own velocity, active only where its density is, and a pass on
# a copy whose velocity is dilated: see test_motion_blur.py). 96x64, about 25 s.
add_test(NAME crosscheck_motion_blur
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_motion_blur.py --blender ${CLOUDBAKE_BLENDER}
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --python-dir ${PROJECT_SOURCE_DIR}/python --work ${CMAKE_CURRENT_BINARY_DIR}/motion_blur)
set_tests_properties(crosscheck_motion_blur PROPERTIES TIMEOUT 180 PROCESSORS 2 LABELS "crosscheck;blender" SKIP_RETURN_CODE 77)

# --lighting physical against Cycles (an independent path tracer checks the physical model): a cloud from two sides and a field,
# 160x107, Cycles 256 samples and the volume bounces the add-on sets for the cloud (converged); mean luminance in the cloud within
# +-15 % and per-pixel correlation >= 0.85. About a minute on two cores.
add_test(NAME crosscheck_light_physical
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_light_physical.py
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --blender ${CLOUDBAKE_BLENDER} --python-dir ${PROJECT_SOURCE_DIR}/python
          --examples ${_examples} --work ${CMAKE_CURRENT_BINARY_DIR}/light_physical
          --samples 256 --threads 2)
set_tests_properties(crosscheck_light_physical PROPERTIES TIMEOUT 400 PROCESSORS 2 LABELS crosscheck SKIP_RETURN_CODE 77)

# The cloud editor (the add-on's templates as Blender objects): operators headless, the
# import/export round trip of every example, a bake through the operator, a cancel,
# variation outlines, a field and a scene export framed as the Blender camera frames it.
add_test(NAME crosscheck_editor
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_editor.py
          --blender ${CLOUDBAKE_BLENDER} --cloudbake $<TARGET_FILE:cloudbake>
          --cloudrender $<TARGET_FILE:cloudrender>
          --examples ${_examples} --work ${CMAKE_CURRENT_BINARY_DIR}/editor)
set_tests_properties(crosscheck_editor PROPERTIES TIMEOUT 300 LABELS crosscheck SKIP_RETURN_CODE 77)
# A sky painted on the editor's weather plane, baked through its operator: the painted half
# covered as painted, the clear half clear (the image's rows where cloudbake reads them).
add_test(NAME crosscheck_editor_weather
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_editor_weather.py
          --blender ${CLOUDBAKE_BLENDER} --cloudbake $<TARGET_FILE:cloudbake>
          --examples ${_examples} --work ${CMAKE_CURRENT_BINARY_DIR}/editor_weather)
set_tests_properties(crosscheck_editor_weather PROPERTIES TIMEOUT 300 LABELS "crosscheck;blender" SKIP_RETURN_CODE 77)

# The reference path tracer: --lighting reference against converged Cycles (512 samples, 512 volume bounces, albedo 1):
# congestus front- and backlit, a cube of optical depth 2 under an overhead sun (160x107), a
# tall thin column under a blue gradient sky (80x240, portrait); mean luminance within +-3 %,
# correlation >= 0.95 after a 2x2 box. Cycles' images are cached in the build tree (the first run renders
# them: minutes); later runs take cloudrender's time only (tens of seconds).
add_test(NAME crosscheck_light_reference
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_light_reference.py
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --blender ${CLOUDBAKE_BLENDER} --python-dir ${PROJECT_SOURCE_DIR}/python
          --examples ${_examples} --work ${CMAKE_CURRENT_BINARY_DIR}/light_reference --threads 2)
set_tests_properties(crosscheck_light_reference PROPERTIES TIMEOUT 1800 PROCESSORS 2
  LABELS "crosscheck;reference" SKIP_RETURN_CODE 77)

# cloudrender --export-light in EEVEE: the exported light as the add-on's emission material
# against cloudrender --lighting physical's picture (160x107) of the front-lit congestus at
# kappa 0.01 and 0.05 and the towering cumulus at 0.05; mean luminance in the cloud within
# +-15 %, correlation >= 0.85. About 40 s a case on an idle machine.
add_test(NAME crosscheck_light_export
  COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_light_export.py
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --blender ${CLOUDBAKE_BLENDER} --python-dir ${PROJECT_SOURCE_DIR}/python
          --examples ${_examples} --work ${CMAKE_CURRENT_BINARY_DIR}/light_export --threads 2)
set_tests_properties(crosscheck_light_export PROPERTIES TIMEOUT 600 PROCESSORS 2 LABELS crosscheck SKIP_RETURN_CODE 77)

# The editor's preview bake in Blender's process through the cloudbake Python module, and
# through the executable (CLOUDBAKE_BLENDER_SUBPROCESS=1): the same file and errors, a stopped
# bake leaves nothing. A few seconds.
if(TARGET _cloudbake)
  add_test(NAME crosscheck_blender_inprocess
    COMMAND ${CLOUDBAKE_PYTHON} ${_cc}/test_blender_inprocess.py
            --blender ${CLOUDBAKE_BLENDER} --cloudbake $<TARGET_FILE:cloudbake>
            --work ${CMAKE_CURRENT_BINARY_DIR}/blender_inprocess)
  set_tests_properties(crosscheck_blender_inprocess PROPERTIES TIMEOUT 300 LABELS "crosscheck;blender" SKIP_RETURN_CODE 77)
endif()
