add_library(cas_emulator STATIC channel_emulator.cpp)
target_include_directories(cas_emulator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(cas_emulator PUBLIC cas_common)
