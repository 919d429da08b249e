add_library(cas_emulator STATIC channel_emulator.cpp)
target_include_directories(cas_emulator PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                          $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/cas>)
target_link_libraries(cas_emulator PUBLIC cas_common)
set_target_properties(cas_emulator PROPERTIES EXPORT_NAME emulator)
add_library(cas::emulator ALIAS cas_emulator)

if(CAS_BUILD_DDS)
  add_executable(channel_emulator channel_emulator_node.cpp emulator_links.cpp)
  target_link_libraries(channel_emulator PRIVATE cas_emulator cas_dds)
endif()
