# libFuzzer targets (CAS_FUZZ=ON, clang). Each runs as
#   fuzz/<target> -max_total_time=S NEW_DIR fuzz/corpus/<target>
# (tests/sanitize/fuzz.sh does, for the ctest tests of label `fuzz`).
function(cas_fuzz name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

cas_fuzz(fuzz_scenario_yaml cas_common)
cas_fuzz(fuzz_scenario_set cas_common)
cas_fuzz(fuzz_channel_csv cas_channel_inputs cas_common)
if(CAS_BUILD_DDS)
  cas_fuzz(fuzz_messages cas_dds cas_robot cas_emulator cas_base)
endif()
