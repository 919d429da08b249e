add_library(cas_common STATIC
  src/config.cpp
  src/detection.cpp
  src/channel.cpp
  src/predictor.cpp
  src/estimator.cpp
  src/point_buckets.cpp
  src/error_probability.cpp
  src/planner.cpp
  src/sensing_gain.cpp
  src/horizon_planner.cpp
  src/world.cpp
  src/csv.cpp
  src/run_id.cpp
  src/validate.cpp
  src/atomic_file.cpp
  src/checkpoint.cpp
  src/simd.cpp
  src/data_files.cpp
  src/channel_fit.cpp
  src/mcap_writer.cpp
)
target_include_directories(cas_common PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The installed programs find share/cas from their own folder (cas/data_files.hpp):
# the relative path from the bin folder to it, never an absolute one.
file(RELATIVE_PATH CAS_BINDIR_TO_DATADIR "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_DATADIR}/cas")
set_property(SOURCE src/data_files.cpp APPEND PROPERTY COMPILE_DEFINITIONS
             CAS_BINDIR_TO_DATADIR="${CAS_BINDIR_TO_DATADIR}")
target_link_libraries(cas_common
  PUBLIC Eigen3::Eigen
  PRIVATE yaml-cpp PkgConfig::FFTW3 fmt::fmt nlohmann_json::nlohmann_json ZLIB::ZLIB)
set_target_properties(cas_common PROPERTIES EXPORT_NAME core)
add_library(cas::core ALIAS cas_common)

# cas::version() (cas/version.hpp): `git describe` at every build, in a library
# of its own so that a new version rebuilds one file and relinks the programs.
set(CAS_VERSION_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/cas_version.cpp)
set(CAS_VERSION_CMD ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CAS_VERSION_CPP}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake)
execute_process(COMMAND ${CAS_VERSION_CMD})
add_custom_target(cas_version_gen COMMAND ${CAS_VERSION_CMD} BYPRODUCTS ${CAS_VERSION_CPP} VERBATIM)
add_library(cas_version STATIC ${CAS_VERSION_CPP})
target_include_directories(cas_version PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(cas_version PROPERTIES EXPORT_NAME version)
add_dependencies(cas_version cas_version_gen)
