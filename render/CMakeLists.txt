# PLACEHOLDER — the render owner replaces this file.
add_executable(cloudrender main.cpp)
target_link_libraries(cloudrender PRIVATE cloudbake::common)
