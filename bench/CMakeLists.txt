find_package(benchmark REQUIRED)
add_executable(bench_plant bench_plant.cpp)
target_link_libraries(bench_plant PRIVATE quadjoule::core benchmark::benchmark benchmark::benchmark_main)
