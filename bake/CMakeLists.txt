# PLACEHOLDER — the bake owner replaces this file.
add_executable(cloudbake main.cpp)
target_link_libraries(cloudbake PRIVATE cloudbake::common)
