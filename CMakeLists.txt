cmake_minimum_required(VERSION 3.16)
project(cas_surveillance VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Reproducibility: no fused multiply-add contraction, so every build of the
# same source on the same ISA computes the same bits.
add_compile_options(-Wall -Wextra -Wpedantic -ffp-contract=off)

option(CAS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(CAS_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(CAS_BUILD_DDS "Build the Fast DDS nodes" ON)
# Sanitizers and fuzzing (README, "Sanitizers and fuzzing"; docs/package.md).
# The ctest tests of label `sanitize`, `fuzz` and `tsan` configure and build
# such a tree themselves (tests/sanitize/), so the main build needs none of these.
#   CAS_SANITIZE=address (or ON): AddressSanitizer + UndefinedBehaviorSanitizer
#   CAS_SANITIZE=thread:          ThreadSanitizer
set(CAS_SANITIZE OFF CACHE STRING "Sanitizer build: OFF, address (ASan + UBSan; ON is the same) or thread (TSan)")
set_property(CACHE CAS_SANITIZE PROPERTY STRINGS OFF ON address thread)
option(CAS_FUZZ "Build the libFuzzer targets of fuzz/ (needs clang)" OFF)
option(CAS_SANITIZE_TESTS "Register the sanitizer and fuzz tests (they build a sanitizer tree)" ON)
option(CAS_WERROR "Treat compiler warnings as errors" OFF)
option(CAS_INSTALL "Generate the install rules and the cas CMake package (docs/package.md)" ON)
string(TOLOWER "${CAS_SANITIZE}" cas_sanitize_kind)
if(cas_sanitize_kind STREQUAL "thread")
  # Races are reported (and fail the process through TSAN_OPTIONS, tests/sanitize/tsan.sh);
  # tests/sanitize/tsan.supp lists the reports inside Fast DDS that are not ours.
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=thread)
elseif(cas_sanitize_kind MATCHES "^(address|on|yes|true|1)$")
  # Every finding aborts the process (no recovery), so a test cannot pass over it.
  add_compile_options(-fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined,float-cast-overflow)
elseif(CAS_SANITIZE)
  message(FATAL_ERROR "CAS_SANITIZE=${CAS_SANITIZE}: expected OFF, address (or ON) or thread")
endif()
if(CAS_WERROR)
  add_compile_options(-Werror)
endif()
if(CAS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CAS_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  # Coverage feedback from every library; only the fuzz targets link the driver.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(ZLIB REQUIRED)  # CRC32 of the MCAP recording (cas/mcap_writer.hpp)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
# The Python module `cas` (python/, docs/python.md): on by default when
# pybind11 (Debian's pybind11-dev) is there. Debian's /usr/bin/python3 is the
# interpreter unless -DPython_EXECUTABLE=... names another.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG QUIET)
# Not in a sanitizer or fuzzing tree: an instrumented extension does not load
# into a plain interpreter (the sanitizer runtime must come first).
set(_cas_python_default ${pybind11_FOUND})
if(CAS_SANITIZE OR CAS_FUZZ)
  set(_cas_python_default OFF)
endif()
option(CAS_BUILD_PYTHON "Build the Python module cas (needs pybind11)" ${_cas_python_default})

if(CAS_BUILD_TESTS)
  enable_testing()
endif()

include(GNUInstallDirs)
# Tells a program run from this build tree where the source tree is (its data
# files: dds/profiles, scenarios, tools), read at run time by cas/data_files.hpp,
# so that no source path is compiled into a program.
file(WRITE "${PROJECT_BINARY_DIR}/cas-build-tree.txt" "${PROJECT_SOURCE_DIR}\n")

add_subdirectory(common)
if(CAS_BUILD_DDS)
  add_subdirectory(dds)
endif()
add_subdirectory(robot_agent)
add_subdirectory(channel_emulator)
add_subdirectory(base_station)
add_subdirectory(live)
add_subdirectory(sim)
add_subdirectory(apps)
if(CAS_BUILD_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "CAS_BUILD_PYTHON needs pybind11 (apt-get install pybind11-dev python3-dev)")
  endif()
  add_subdirectory(python)
endif()

if(CAS_BUILD_TESTS)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(CAS_FUZZ)
  add_subdirectory(fuzz)
endif()
if(CAS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# install() rules and the cas package (find_package(cas), cas:: targets).
if(CAS_INSTALL)
  include(cmake/CasInstall.cmake)
endif()
