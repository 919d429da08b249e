add_library(cas_simulation STATIC simulation.cpp montecarlo.cpp study.cpp)
target_include_directories(cas_simulation PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cas>)
target_link_libraries(cas_simulation PUBLIC cas_robot cas_emulator cas_base Threads::Threads
                      PRIVATE cas_version fmt::fmt nlohmann_json::nlohmann_json)
set_target_properties(cas_simulation PROPERTIES EXPORT_NAME sim)
add_library(cas::sim ALIAS cas_simulation)
