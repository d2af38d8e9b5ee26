# Google Benchmark micro-benchmarks (not part of ctest: timings are measured, never asserted).
find_package(benchmark REQUIRED)
add_executable(triax_benchmarks engine_benchmarks.cpp)
target_link_libraries(triax_benchmarks PRIVATE engine benchmark::benchmark)
target_compile_definitions(triax_benchmarks PRIVATE TRIAX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
