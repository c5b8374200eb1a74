find_package(benchmark REQUIRED)

add_executable(svi_bench_store bench_store.cpp)
target_link_libraries(svi_bench_store PRIVATE svi::sparse svi::warnings benchmark::benchmark)
