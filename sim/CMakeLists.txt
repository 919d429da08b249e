add_library(cas_simulation STATIC simulation.cpp montecarlo.cpp study.cpp)
target_include_directories(cas_simulation PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cas_simulation PUBLIC cas_robot cas_emulator cas_base Threads::Threads PRIVATE cas_version fmt::fmt nlohmann_json::nlohmann_json)
