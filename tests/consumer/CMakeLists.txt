# A tiny project built against an installed quadjoule (tests/CMakeLists.txt runs it).
cmake_minimum_required(VERSION 3.25)
project(quadjoule_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(quadjoule 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE quadjoule::sim)
