# install() rules and the `cas` CMake package (docs/package.md).
#
#   <prefix>/bin/                      the programs
#   <prefix>/include/cas/              cas::core headers, and the role headers
#                                      (robot_agent.hpp, simulation.hpp, ...)
#   <prefix>/include/cas_dds/, cas_idl/  cas::dds, cas::idl headers (with DDS)
#   <prefix>/lib/                      the static libraries
#   <prefix>/lib/cmake/cas/            casConfig.cmake, casConfigVersion.cmake, casTargets.cmake
#   <prefix>/share/cas/profiles/       the DDS XML profiles (loopback.xml is the nodes' default)
#   <prefix>/share/cas/scenarios/      the shipped scenarios
#   <prefix>/share/cas/tools/          the figure scripts (cas_sim --runs draws with one)
#
# The programs find share/cas from their own location (cas/data_files.hpp).
include(CMakePackageConfigHelpers)

set(CAS_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/cas" CACHE STRING
    "where casConfig.cmake is installed, relative to the prefix")
set(CAS_INSTALL_DATADIR "${CMAKE_INSTALL_DATADIR}/cas")

# --- libraries and headers --------------------------------------------------------
set(cas_libraries cas_common cas_version cas_robot cas_emulator cas_base cas_simulation)
if(CAS_BUILD_DDS)
  list(APPEND cas_libraries cas_lockstep cas_idl cas_dds)
endif()
install(TARGETS ${cas_libraries} EXPORT casTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY common/include/cas DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
# The role headers include each other by their bare names ("base_station.hpp"):
# one folder keeps that working.
install(FILES robot_agent/robot_agent.hpp robot_agent/callback_planner.hpp robot_agent/recent_maps.hpp robot_agent/robot_intake.hpp channel_emulator/channel_emulator.hpp base_station/base_station.hpp
              base_station/results_writer.hpp base_station/run_recorder.hpp base_station/node_checkpoint.hpp base_station/step_intake.hpp
              sim/simulation.hpp sim/montecarlo.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/cas)
if(CAS_BUILD_DDS)
  install(DIRECTORY dds/include/cas_dds DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
  install(FILES "${PROJECT_BINARY_DIR}/dds/generated/cas_idl/cas.h"
                "${PROJECT_BINARY_DIR}/dds/generated/cas_idl/casPubSubTypes.h"
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/cas_idl)
endif()

# --- programs ----------------------------------------------------------------------
# The test drivers (dds_selftest, dds_inject, dds_sec_probe) and bench_core stay in the build tree.
set(cas_programs cas_sim cas_channel)
if(CAS_BUILD_DDS)
  list(APPEND cas_programs robot_agent channel_emulator base_station dds_pingpong)
endif()
install(TARGETS ${cas_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# --- data files ----------------------------------------------------------------------
install(DIRECTORY dds/profiles/ DESTINATION ${CAS_INSTALL_DATADIR}/profiles FILES_MATCHING PATTERN "*.xml")
install(DIRECTORY scenarios/ DESTINATION ${CAS_INSTALL_DATADIR}/scenarios FILES_MATCHING PATTERN "*.yaml")
install(PROGRAMS tools/plot_montecarlo.py tools/plot_results.py tools/plot_tradeoff.py
        DESTINATION ${CAS_INSTALL_DATADIR}/tools)

# --- the package -----------------------------------------------------------------------
install(EXPORT casTargets NAMESPACE cas:: FILE casTargets.cmake DESTINATION ${CAS_INSTALL_CMAKEDIR})
configure_package_config_file(cmake/casConfig.cmake.in "${PROJECT_BINARY_DIR}/cmake/casConfig.cmake"
                              INSTALL_DESTINATION ${CAS_INSTALL_CMAKEDIR}
                              PATH_VARS CAS_INSTALL_DATADIR)
# 0.x: a minor version may change the API.
write_basic_package_version_file("${PROJECT_BINARY_DIR}/cmake/casConfigVersion.cmake"
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${PROJECT_BINARY_DIR}/cmake/casConfig.cmake" "${PROJECT_BINARY_DIR}/cmake/casConfigVersion.cmake"
        DESTINATION ${CAS_INSTALL_CMAKEDIR})
