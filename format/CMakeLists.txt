# cloudbake::format — the two file formats (templates and scenes, version 1): the key table
# with every default and range, the located reader over it, and the typed sections the
# baker and the renderer use. Both executables and the Blender add-on's tests read files
# through it; nothing else parses a template or scene.
add_library(cloudbake_format STATIC
  src/keys.cpp
  src/reader.cpp
  src/template.cpp
  src/mesh.cpp
  src/scene.cpp
  src/input.cpp
  src/dump.cpp
)
add_library(cloudbake::format ALIAS cloudbake_format)
set_target_properties(cloudbake_format PROPERTIES EXPORT_NAME format)
target_include_directories(cloudbake_format PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cloudbake_format PUBLIC cloudbake::common PRIVATE $<BUILD_INTERFACE:cloudbake_warnings>)

# Prints the key table as JSON: the schema test compares it with schema/*.schema.json.
add_executable(cloudbake_format_table tools/format_table.cpp)
target_link_libraries(cloudbake_format_table PRIVATE cloudbake::format cloudbake_warnings)
