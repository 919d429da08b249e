# cas_live: the live stream (live_server.hpp), a Foxglove WebSocket server
# on websocketpp with Boost.Asio (both header-only: Debian's
# libwebsocketpp-dev and libboost-dev). Linked into cas_sim and the base
# station; not part of the installed package.
find_package(websocketpp REQUIRED)
find_package(Boost 1.66 REQUIRED)
add_library(cas_live STATIC live_server.cpp)
target_include_directories(cas_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(cas_live SYSTEM PRIVATE ${WEBSOCKETPP_INCLUDE_DIR} ${Boost_INCLUDE_DIRS})
target_link_libraries(cas_live PUBLIC cas_base PRIVATE Threads::Threads spdlog::spdlog nlohmann_json::nlohmann_json PUBLIC CLI11::CLI11)
