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
  src/channel_fit.cpp
)
target_include_directories(cas_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(cas_common
  PUBLIC Eigen3::Eigen
  PRIVATE yaml-cpp PkgConfig::FFTW3 fmt::fmt nlohmann_json::nlohmann_json)
