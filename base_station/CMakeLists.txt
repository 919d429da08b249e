add_library(cas_base STATIC base_station.cpp results_writer.cpp)
target_include_directories(cas_base PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cas_base PUBLIC cas_common cas_emulator PRIVATE cas_version fmt::fmt nlohmann_json::nlohmann_json)

if(CAS_BUILD_DDS)
  add_executable(base_station base_station_node.cpp)
  target_link_libraries(base_station PRIVATE cas_base cas_dds nlohmann_json::nlohmann_json)
endif()
