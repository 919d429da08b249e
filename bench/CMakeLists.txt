add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE cas_simulation benchmark::benchmark)
target_compile_definitions(bench_core PRIVATE CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
