# One test program per unit; each registered with ctest via gtest discovery.
include(GoogleTest)

function(cas_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE cas_simulation GTest::gtest_main fmt::fmt nlohmann_json::nlohmann_json)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CAS_SIM_EXE="$<TARGET_FILE:cas_sim>"
    CAS_CHANNEL_EXE="$<TARGET_FILE:cas_channel>")
  add_dependencies(${name} cas_sim cas_channel)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

# Equations and models
cas_test(test_detection)
cas_test(test_fusion)
cas_test(test_channel_field)
cas_test(test_predictor)
# Configuration, planning, roles, whole runs, command lines
cas_test(test_config)
cas_test(test_planner)
cas_test(test_roles)
cas_test(test_simulation)
cas_test(test_cli)
