add_executable(cas_sim cas_sim.cpp)
target_link_libraries(cas_sim PRIVATE cas_simulation CLI11::CLI11 fmt::fmt spdlog::spdlog nlohmann_json::nlohmann_json)
target_compile_definitions(cas_sim PRIVATE CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(cas_channel cas_channel.cpp)
target_link_libraries(cas_channel PRIVATE cas_common CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json)
