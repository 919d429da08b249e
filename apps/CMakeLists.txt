add_executable(cas_sim cas_sim.cpp)
target_link_libraries(cas_sim PRIVATE cas_simulation cas_live cas_version CLI11::CLI11 fmt::fmt spdlog::spdlog nlohmann_json::nlohmann_json)
target_compile_definitions(cas_sim PRIVATE CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The input files of cas_channel (also read by fuzz/fuzz_channel_csv).
add_library(cas_channel_inputs STATIC channel_inputs.cpp)
target_include_directories(cas_channel_inputs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cas_channel_inputs PUBLIC cas_common PRIVATE fmt::fmt)

add_executable(cas_channel cas_channel.cpp)
target_link_libraries(cas_channel PRIVATE cas_channel_inputs cas_common CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
