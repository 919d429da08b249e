add_library(cas_robot STATIC robot_agent.cpp callback_planner.cpp robot_intake.cpp)
target_include_directories(cas_robot PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cas>)
target_link_libraries(cas_robot PUBLIC cas_common)
set_target_properties(cas_robot PROPERTIES EXPORT_NAME robot)
add_library(cas::robot ALIAS cas_robot)

if(CAS_BUILD_DDS)
  add_executable(robot_agent robot_agent_node.cpp robot_agent_steps.cpp node_links.cpp)
  target_link_libraries(robot_agent PRIVATE cas_robot cas_dds)
endif()
