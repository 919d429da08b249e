add_library(cas_base STATIC base_station.cpp results_writer.cpp run_recorder.cpp node_checkpoint.cpp step_intake.cpp)
target_include_directories(cas_base PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cas>)
target_link_libraries(cas_base PUBLIC cas_common nlohmann_json::nlohmann_json PRIVATE cas_version fmt::fmt)
set_target_properties(cas_base PROPERTIES EXPORT_NAME base_station)
add_library(cas::base_station ALIAS cas_base)

if(CAS_BUILD_DDS)
  add_executable(base_station base_station_node.cpp base_station_steps.cpp node_io.cpp)
  target_link_libraries(base_station PRIVATE cas_base cas_live cas_dds nlohmann_json::nlohmann_json)
endif()
