# Format tests: the schemas agree with the parser's key table; random schema-valid files are
# read alike by cloudbake, cloudrender and the Blender add-on's reader.
add_test(NAME format.schema_table
  COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_schema_table.py
          --table-tool $<TARGET_FILE:cloudbake_format_table> --schema-dir ${CMAKE_SOURCE_DIR}/schema)
add_test(NAME format.property
  COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_property.py
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --schema-dir ${CMAKE_SOURCE_DIR}/schema --python-dir ${CMAKE_SOURCE_DIR}/python --cases 300)
set_tests_properties(format.schema_table format.property PROPERTIES LABELS format TIMEOUT 600)

# docs/FORMATS.md documents every key of the key table with the table's type, range and
# default; one unittest method per test.
foreach(case template scene each_key_once)
  add_test(NAME format.doc_${case}
           COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_formats_doc.py
                   --table $<TARGET_FILE:cloudbake_format_table> --doc ${PROJECT_SOURCE_DIR}/docs/FORMATS.md
                   FormatsDoc.test_${case})
  set_tests_properties(format.doc_${case} PROPERTIES LABELS format)
endforeach()

# Nothing silently ignored: schema-invalid variants of every example (a misspelt key in every
# object, wrong types, out-of-range values, required keys removed, noise keys of the other
# space) are refused by the schema, by cloudbake and by cloudrender, exit 2 and the key named.
add_test(NAME format.invalid_variants
  COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_invalid_variants.py
          --cloudbake $<TARGET_FILE:cloudbake> --cloudrender $<TARGET_FILE:cloudrender>
          --schema-dir ${CMAKE_SOURCE_DIR}/schema --examples ${PROJECT_SOURCE_DIR}/examples)
set_tests_properties(format.invalid_variants PROPERTIES LABELS format TIMEOUT 300 PROCESSORS 2)

# Every relative link, image and #anchor of README.md and docs/*.md resolves.
add_test(NAME docs.links
  COMMAND ${CLOUDBAKE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_doc_links.py --root ${PROJECT_SOURCE_DIR})
set_tests_properties(docs.links PROPERTIES LABELS "format;docs")
