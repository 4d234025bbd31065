# A program outside the cloudbake tree, built against an installed cloudbake
# (tests/install/install_test.cmake configures it with CMAKE_PREFIX_PATH=<prefix>).
cmake_minimum_required(VERSION 3.20)
project(cloudbake_consumer LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(cloudbake 0.1 REQUIRED)

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE cloudbake::bake cloudbake::render)
