# cas_live: the live stream (live_server.hpp), a Foxglove WebSocket server
# on websocketpp with Boost.Asio (both header-only: Debian's
# libwebsocketpp-dev and libboost-dev), and the page it serves at GET /
# (page.html, embedded at build time). Linked into cas_sim and the base
# station; not part of the installed package.
find_package(websocketpp REQUIRED)
find_package(Boost 1.66 REQUIRED)
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/page.cpp
  COMMAND ${CMAKE_COMMAND} -DIN=${CMAKE_CURRENT_SOURCE_DIR}/page.html -DOUT=${CMAKE_CURRENT_BINARY_DIR}/page.cpp
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_page.cmake
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/page.html ${CMAKE_CURRENT_SOURCE_DIR}/embed_page.cmake
  COMMENT "Embedding live/page.html")
add_library(cas_live STATIC live_server.cpp ${CMAKE_CURRENT_BINARY_DIR}/page.cpp)
target_include_directories(cas_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(cas_live SYSTEM PRIVATE ${WEBSOCKETPP_INCLUDE_DIR} ${Boost_INCLUDE_DIRS})
target_link_libraries(cas_live PUBLIC cas_base CLI11::CLI11 PRIVATE Threads::Threads spdlog::spdlog nlohmann_json::nlohmann_json)
