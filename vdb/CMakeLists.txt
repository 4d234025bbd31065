# cloudbake::vdb — reading the OpenVDB (file versions 222–225) and NanoVDB file formats
# without libopenvdb, into the 5-4-3 tree of include/cloudbake/vdb/tree.h; the one half-float
# codec (half.h) and the one huge-page arena (page_buffer.h) of the project. Laid out by
# layer as OpenVDB's io/ is: codes (include/cloudbake/vdb/codes.h, src/format.h), the byte
# cursor, the archive and grid descriptors, transforms, tree topology, values and their
# compression, NanoVDB; src/reader.cpp is the public API (include/cloudbake/vdb/reader.h).
# The headers under src/ are private.
find_package(ZLIB REQUIRED)
# blosc and zlib: the compressions of VDB and NanoVDB files.
find_library(CLOUDBAKE_BLOSC_LIBRARY NAMES blosc REQUIRED)

add_library(cloudbake_vdb STATIC
  src/page_buffer.cpp
  src/byte_cursor.cpp
  src/archive.cpp
  src/transform.cpp
  src/topology.cpp
  src/values.cpp
  src/nanovdb.cpp
  src/join.cpp
  src/reader.cpp
  src/info_json.cpp
)
add_library(cloudbake::vdb ALIAS cloudbake_vdb)
set_target_properties(cloudbake_vdb PROPERTIES EXPORT_NAME vdb)
target_include_directories(cloudbake_vdb PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cloudbake_vdb
  PUBLIC cloudbake::common
  PRIVATE TBB::tbb ZLIB::ZLIB ${CLOUDBAKE_BLOSC_LIBRARY} $<BUILD_INTERFACE:cloudbake_warnings>)
