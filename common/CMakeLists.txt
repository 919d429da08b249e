add_library(cas_common STATIC
  src/config.cpp
  src/detection.cpp
  src/channel.cpp
  src/predictor.cpp
  src/estimator.cpp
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
)
target_include_directories(cas_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cas_common
  PUBLIC Eigen3::Eigen
  PRIVATE yaml-cpp PkgConfig::FFTW3 fmt::fmt nlohmann_json::nlohmann_json)

# cas::version() (cas/version.hpp): `git describe` at every build, in a library
# of its own so that a new version rebuilds one file and relinks the programs.
set(CAS_VERSION_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/cas_version.cpp)
set(CAS_VERSION_CMD ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${CAS_VERSION_CPP}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/version.cmake)
execute_process(COMMAND ${CAS_VERSION_CMD})
add_custom_target(cas_version_gen COMMAND ${CAS_VERSION_CMD} BYPRODUCTS ${CAS_VERSION_CPP} VERBATIM)
add_library(cas_version STATIC ${CAS_VERSION_CPP})
target_include_directories(cas_version PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
add_dependencies(cas_version cas_version_gen)
