add_library(cas_emulator STATIC channel_emulator.cpp)
target_include_directories(cas_emulator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cas_emulator PUBLIC cas_common)

if(CAS_BUILD_DDS)
  add_executable(channel_emulator channel_emulator_node.cpp)
  target_link_libraries(channel_emulator PRIVATE cas_emulator cas_dds)
endif()
