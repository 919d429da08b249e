# Fast DDS layer: IDL type support (cas_idl), RAII helpers (cas_dds), the
# ping-pong benchmark and a self test. Everything here is loopback-safe by
# default: cas_dds loads dds/profiles/loopback.xml unless told otherwise.
#
# Targets:
#   cas_idl        static lib, fastddsgen output of idl/cas.idl (generated at
#                  build time into ${CMAKE_CURRENT_BINARY_DIR}/generated; never
#                  committed). Include as <cas_idl/cas.h>, <cas_idl/casPubSubTypes.h>.
#   cas_dds        static lib, include <cas_dds/...>; links cas_idl.
#   dds_pingpong   round-trip benchmark (dds/bench_pingpong.sh runs it).
#   dds_selftest   end-to-end checks of the helpers over loopback.

find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(Threads REQUIRED)
find_program(FASTDDSGEN_EXECUTABLE fastddsgen)
if(NOT FASTDDSGEN_EXECUTABLE)
  message(FATAL_ERROR "fastddsgen not found (Debian: apt-get install fastddsgen default-jre-headless)")
endif()

# --- cas_idl: type support generated at build time ---------------------------
# (exported as cas::idl and cas::dds; cmake/CasInstall.cmake installs them)
get_filename_component(CAS_IDL_FILE "${CMAKE_CURRENT_SOURCE_DIR}/../idl/cas.idl" ABSOLUTE)
set(CAS_IDL_GEN_ROOT "${CMAKE_CURRENT_BINARY_DIR}/generated")
set(CAS_IDL_GEN_DIR "${CAS_IDL_GEN_ROOT}/cas_idl")
set(CAS_IDL_GENERATED
  "${CAS_IDL_GEN_DIR}/cas.h"
  "${CAS_IDL_GEN_DIR}/cas.cxx"
  "${CAS_IDL_GEN_DIR}/casPubSubTypes.h"
  "${CAS_IDL_GEN_DIR}/casPubSubTypes.cxx")
# fastddsgen fails if the -d directory does not exist: create it at configure
# time (so WORKING_DIRECTORY is valid) and again in the command (a user may
# wipe the generated tree between builds).
file(MAKE_DIRECTORY "${CAS_IDL_GEN_DIR}")
add_custom_command(
  OUTPUT ${CAS_IDL_GENERATED}
  COMMAND "${CMAKE_COMMAND}" -E make_directory "${CAS_IDL_GEN_DIR}"
  COMMAND "${FASTDDSGEN_EXECUTABLE}" -replace -d "${CAS_IDL_GEN_DIR}" "${CAS_IDL_FILE}"
  DEPENDS "${CAS_IDL_FILE}"
  WORKING_DIRECTORY "${CAS_IDL_GEN_DIR}"
  COMMENT "fastddsgen: generating C++ type support for idl/cas.idl"
  VERBATIM)

add_library(cas_idl STATIC ${CAS_IDL_GENERATED})
target_include_directories(cas_idl SYSTEM PUBLIC $<BUILD_INTERFACE:${CAS_IDL_GEN_ROOT}>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cas_idl PUBLIC fastrtps fastcdr)
# Generated code is not ours to lint.
target_compile_options(cas_idl PRIVATE -Wno-pedantic -Wno-unused-parameter)

# --- cas_lockstep: the lockstep and fault policies, without middleware -------
# (peer.hpp, coordinator.hpp, step_driver.hpp: events in, actions out, time
# injected through clock.hpp); unit-tested with a fake clock, no DDS.
add_library(cas_lockstep STATIC
  src/lockstep/peer.cpp
  src/lockstep/coordinator.cpp
  src/lockstep/step_driver.cpp)
target_include_directories(cas_lockstep PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/../common/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(cas_lockstep PUBLIC fmt::fmt)
set_target_properties(cas_lockstep PROPERTIES EXPORT_NAME lockstep)
add_library(cas::lockstep ALIAS cas_lockstep)

# --- cas_dds: RAII helpers -----------------------------------------------------
add_library(cas_dds STATIC
  src/domain.cpp
  src/participant.cpp
  src/endpoint.cpp
  src/convert.cpp
  src/presence.cpp
  src/security.cpp
  src/node.cpp
  src/checkpointer.cpp
  src/run_end.cpp
  src/trace.cpp)
target_include_directories(cas_dds PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  # cas/messages.hpp (header only) for the plain <-> wire conversions.
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/../common/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# OpenSSL (libssl-dev, which libfastrtps-dev depends on) checks the
# DDS-Security files before Fast DDS sees them (src/security.cpp).
find_package(OpenSSL REQUIRED)
target_link_libraries(cas_dds PUBLIC cas_lockstep cas_idl Threads::Threads cas_common CLI11::CLI11 spdlog::spdlog
                      PRIVATE OpenSSL::Crypto)
# The fallback profile file when neither a path nor FASTRTPS_DEFAULT_PROFILES_FILE
# is given, loopback.xml, is found at run time (cas_dds::default_profiles_file()):
# <prefix>/share/cas/profiles/ when installed, profiles/ here from the build tree.
set_target_properties(cas_idl PROPERTIES EXPORT_NAME idl)
set_target_properties(cas_dds PROPERTIES EXPORT_NAME dds)
add_library(cas::idl ALIAS cas_idl)
add_library(cas::dds ALIAS cas_dds)

# --- programs -------------------------------------------------------------------
add_executable(dds_pingpong apps/pingpong.cpp)
target_link_libraries(dds_pingpong PRIVATE cas_dds)

add_executable(dds_selftest tests/selftest.cpp)
target_link_libraries(dds_selftest PRIVATE cas_dds)
target_compile_definitions(dds_selftest PRIVATE
  CAS_DDS_SHM_CLEAN="${CMAKE_CURRENT_SOURCE_DIR}/shm_clean.sh")

# Registered only when the top level builds tests. Each test uses its own DDS
# domain so the tests can run in parallel with each other (ctest -j) without
# cross-talk, and runs under check_loopback.sh so a profile regression that
# leaks traffic off the loopback fails the suite.
if(CAS_BUILD_TESTS)
  enable_testing()
  add_test(NAME dds_selftest
    COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_loopback.sh" $<TARGET_FILE:dds_selftest> --domain 87)
  add_test(NAME dds_pingpong_loopback
    COMMAND "${CMAKE_CURRENT_SOURCE_DIR}/check_loopback.sh"
            $<TARGET_FILE:dds_pingpong> --role both --domain 88 --samples 200)
  set_tests_properties(dds_selftest dds_pingpong_loopback PROPERTIES LABELS dds TIMEOUT 120)
endif()

add_executable(dds_inject tests/inject.cpp)
target_link_libraries(dds_inject PRIVATE cas_dds)

# Tries what DDS-Security must refuse (tests/e2e/security_e2e.sh).
add_executable(dds_sec_probe tests/sec_probe.cpp)
target_link_libraries(dds_sec_probe PRIVATE cas_dds)
