add_library(cas_robot STATIC robot_agent.cpp callback_planner.cpp)
target_include_directories(cas_robot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cas_robot PUBLIC cas_common)

if(CAS_BUILD_DDS)
  add_executable(robot_agent robot_agent_node.cpp)
  target_link_libraries(robot_agent PRIVATE cas_robot cas_dds)
endif()
