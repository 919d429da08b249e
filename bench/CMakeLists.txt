add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE cas_simulation benchmark::benchmark)
target_compile_definitions(bench_core PRIVATE CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The robots' eq. 13 against their links (issue 25; docs/results.md).
add_executable(expected_connectivity expected_connectivity.cpp)
target_link_libraries(expected_connectivity PRIVATE cas_simulation)
