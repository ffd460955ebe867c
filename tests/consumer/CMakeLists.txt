# Two tiny programs built against an installed quadjoule (tests/CMakeLists.txt runs them).
cmake_minimum_required(VERSION 3.25)
project(quadjoule_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(quadjoule 0.1 REQUIRED COMPONENTS plan)
# Plans and flies: the planner component.
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE quadjoule::plan quadjoule::sim)
# Only flies a plan from its files: the flight libraries alone.
add_executable(flight_only fly.cpp)
target_link_libraries(flight_only PRIVATE quadjoule::sim)
