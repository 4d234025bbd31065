# cloudbake::common — plumbing shared by the baker and the renderer:
# error kinds and exit codes, atomic output, signal handling, progress, JSON with locations.
add_library(cloudbake_common STATIC
  src/error.cpp
  src/strings.cpp
  src/atomic_output.cpp
  src/signals.cpp
  src/progress.cpp
  src/json.cpp
  src/json_object.cpp
  src/system.cpp
  src/frames.cpp
)
add_library(cloudbake::common ALIAS cloudbake_common)
set_target_properties(cloudbake_common PROPERTIES EXPORT_NAME common)
target_include_directories(cloudbake_common PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(cloudbake_common PUBLIC CLOUDBAKE_VERSION="${CLOUDBAKE_VERSION_STRING}")
target_link_libraries(cloudbake_common PUBLIC Threads::Threads PRIVATE $<BUILD_INTERFACE:cloudbake_warnings>)
