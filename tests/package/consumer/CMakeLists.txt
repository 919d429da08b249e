# A user's project built against an installed cas (tests/package/package_test.sh).
cmake_minimum_required(VERSION 3.16)
project(cas_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(cas 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE cas::sim)
