# One test program per unit; each registered with ctest via gtest discovery.
include(GoogleTest)

# cas_test(NAME [LABEL L]): LABEL marks a long test program (run it with ctest -L L).
function(cas_test name)
  cmake_parse_arguments(arg "" "LABEL" "" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE cas_simulation GTest::gtest_main fmt::fmt nlohmann_json::nlohmann_json)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    CAS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CAS_SIM_EXE="$<TARGET_FILE:cas_sim>"
    CAS_CHANNEL_EXE="$<TARGET_FILE:cas_channel>")
  add_dependencies(${name} cas_sim cas_channel)
  if(arg_LABEL)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 LABELS ${arg_LABEL})
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endfunction()

# Equations and models
cas_test(test_detection)
cas_test(test_sensing_gain)
cas_test(test_fusion)
cas_test(test_error_probability)
cas_test(test_channel_field)
cas_test(test_predictor)
cas_test(test_estimator)
cas_test(test_estimator_tracks LABEL calibration)
cas_test(test_point_buckets)
cas_test(test_cell_pages)
# Configuration, planning, roles, whole runs, command lines
cas_test(test_config)
cas_test(test_planner)
cas_test(test_horizon_planner)
cas_test(test_roles)
cas_test(test_simulation)
cas_test(test_cli)
cas_test(test_montecarlo)
cas_test(test_bad_input)
cas_test(test_validate)
cas_test(test_checkpoint)
cas_test(test_mcap_writer)
cas_test(test_run_recorder)

# End-to-end tests of the distributed system (one DDS domain per case):
# cas_e2e_cases(SCRIPT PREFIX LABELS TIMEOUT CASE...) registers PREFIX_CASE
# as `e2e/SCRIPT BUILD CASE`. Each case owns its domains; the cases run one
# at a time (RESOURCE_LOCK cas_e2e: a case's nodes time their peers), beside
# the unit tests and the tree builds (their load is what the loaded rounds of
# docs/testing.md run them under), not alone (RUN_SERIAL would leave a core
# idle while a case waits on discovery and timers).
function(cas_e2e_cases script prefix labels timeout)
  foreach(case ${ARGN})
    add_test(NAME ${prefix}_${case} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/e2e/${script} ${PROJECT_BINARY_DIR} ${case})
    set_tests_properties(${prefix}_${case} PROPERTIES LABELS "${labels}" TIMEOUT ${timeout} RESOURCE_LOCK cas_e2e)
  endforeach()
endfunction()
if(CAS_BUILD_DDS)
  # The node code that needs no DDS traffic (the stall watchdog).
  add_executable(test_node test_node.cpp)
  target_link_libraries(test_node PRIVATE cas_dds GTest::gtest_main)
  gtest_discover_tests(test_node DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
  # The lockstep and fault policies with a fake clock: no DDS traffic.
  add_executable(test_lockstep test_lockstep.cpp)
  target_link_libraries(test_lockstep PRIVATE cas_lockstep GTest::gtest_main)
  gtest_discover_tests(test_lockstep DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60)
  # dds/shm_clean.sh, which the e2e cases' leftover check relies on.
  add_test(NAME dds_shm_clean COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/e2e/shm_clean_test.sh)
  set_tests_properties(dds_shm_clean PROPERTIES LABELS dds TIMEOUT 60)
  cas_e2e_cases(dds_e2e.sh dds_e2e "dds;e2e" 180
    paper shared horizon corner order_base_first order_robots_first order_emulator_last kill_robot teardown_hang interrupt two_runs
    malformed undecodable duplicate_id discovery_timeout bad_input mcap live)
  set_tests_properties(dds_e2e_mcap PROPERTIES LABELS "dds;e2e;mcap")
  set_tests_properties(dds_e2e_live PROPERTIES LABELS "dds;e2e;live" SKIP_RETURN_CODE 77)
endif()

# Team sizes other than the shipped three (tests/e2e/team_e2e.sh): 1, 4, 8
# (shared measurements), large.yaml's 16 on 10^6 cells, start orders at 8,
# a machine under load, a kill at 16; 32 and 64 robots (the loader's
# maximum) are labelled slow (they run in .ci/run too).
if(CAS_BUILD_DDS)
  cas_e2e_cases(team_e2e.sh team_e2e "dds;e2e;team" 300
    team1 team4_corners team8_shared large order8_robots_first order8_base_first order8_emulator_last load kill16 team32
    team64)
  set_tests_properties(team_e2e_team32 team_e2e_team64 PROPERTIES LABELS "dds;e2e;team;slow")
endif()

# Faults and shared domains (tests/e2e/fault_e2e.sh): two runs on one domain,
# the same run twice, a paused robot, 10 % and 30 % datagram loss.
if(CAS_BUILD_DDS)
  cas_e2e_cases(fault_e2e.sh fault_e2e "dds;e2e;fault" 300 two_runs_one_domain same_run_twice pause lossy10 lossy30)
endif()

# DDS-Security (tests/e2e/security_e2e.sh, domains 20-23 and 25): run_local.sh
# --secure equals cas_sim; a participant without a certificate reads and
# changes nothing; robot 1's identity cannot write another's map, a step
# command or another's Hello, neither by its permissions nor with forged
# ones; bad or mismatched files exit 2 naming them.
if(CAS_BUILD_DDS)
  cas_e2e_cases(security_e2e.sh security_e2e "dds;e2e;security" 120 secure_paper rogue insider forged bad_files)
endif()

# Restarts with nothing lost (tests/e2e/resume_e2e.sh): each role killed -9
# and resumed, two kills in one run, a kill halfway through a checkpoint,
# shared measurements, checkpoints that must be refused.
if(CAS_BUILD_DDS)
  cas_e2e_cases(resume_e2e.sh resume_e2e "dds;e2e;fault;resume" 300 robot emulator base twice torn shared refused)
  # Each role killed at a chosen point, from the first step to after the end.
  cas_e2e_cases(resume_e2e.sh resume_e2e "dds;e2e;fault;resume;kill" 300
    kill_robot_first kill_robot_middle kill_robot_last kill_robot_final kill_robot_finished
    kill_emulator_first kill_emulator_middle kill_emulator_last kill_emulator_final kill_emulator_finished
    kill_base_first kill_base_middle kill_base_last kill_base_final kill_base_finished kill_base_summary)
endif()

# The figure tools (skipped, exit 77, where matplotlib is missing).
add_test(NAME plot_tools COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_plots.sh ${PROJECT_BINARY_DIR})
set_tests_properties(plot_tools PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180 LABELS tools)
# tools/animate.py: MP4 (ffprobe) and GIF (Pillow) frame counts, bad input
# (skipped, 77, without matplotlib or cas_sim; its MP4 or GIF cases without
# ffmpeg or python3-pil).
add_test(NAME animate COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_animate.sh ${PROJECT_BINARY_DIR})
set_tests_properties(animate PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180 LABELS tools)

# scripts/run_local.sh's command line: SCENARIO and flags in any order,
# --strategy, and messages naming the flag (stand-in nodes, no DDS; a few
# seconds).
# The MCAP recordings read by the reference reader, @mcap/core from npm
# (installed once into the build tree; skipped, 77, without node and npm).
add_test(NAME mcap_reader COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_mcap.sh ${PROJECT_BINARY_DIR})
set_tests_properties(mcap_reader PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS mcap)
add_test(NAME live_stream COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_live.sh ${PROJECT_BINARY_DIR})
set_tests_properties(live_stream PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 LABELS "live;mcap" RUN_SERIAL TRUE)  # it times runs
add_test(NAME live_page COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_page.sh ${PROJECT_BINARY_DIR})
set_tests_properties(live_page PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS "live;browser")
add_test(NAME run_local_flags COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/test_run_local.sh ${PROJECT_BINARY_DIR})
set_tests_properties(run_local_flags PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS tools)

# Multi-host: every role in its own network namespace (veth pairs to a
# bridge, made and removed by the test), through a Discovery Server and by
# multicast on the test's own bridge. Skipped (77) when not root.
if(CAS_BUILD_DDS)
  cas_e2e_cases(netns_e2e.sh netns_e2e "dds;e2e" 120 discovery multicast)
  set_tests_properties(netns_e2e_discovery netns_e2e_multicast PROPERTIES SKIP_RETURN_CODE 77)
endif()

# The deployment files: docker-compose config -q and static checks of the
# Dockerfile (no Docker engine is needed). Skipped (77) without docker-compose.
add_test(NAME docker_compose_config COMMAND ${PROJECT_SOURCE_DIR}/docker/check.sh ${PROJECT_BINARY_DIR})
set_tests_properties(docker_compose_config PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS deploy)

# Sanitizers and fuzzing (README, "Sanitizers and fuzzing"): one test builds a
# separate tree with clang, ASan + UBSan and the libFuzzer targets
# (tests/sanitize/tree.sh); the others run in it: every unit test, the
# distributed paper run, and each fuzz target for a bounded time from its
# committed corpus. Not registered inside that tree itself.
if(CAS_SANITIZE_TESTS AND NOT CAS_SANITIZE)
  set(CAS_SANITIZE_TREE ${PROJECT_BINARY_DIR}/sanitize-tree CACHE PATH "where the sanitize tests build the sanitizer tree")
  set(CAS_SAN ${CMAKE_CURRENT_SOURCE_DIR}/sanitize)
  add_test(NAME sanitize_build COMMAND ${CAS_SAN}/tree.sh ${PROJECT_BINARY_DIR} ${CAS_SANITIZE_TREE})
  # The tree builds (this one and tsan_build) compile on every core: one after
  # the other (RESOURCE_LOCK cas_compile), started first (COST), beside the
  # image build of docker_setup and the other tests rather than alone, which
  # left the cores idle while the end-to-end cases waited on discovery and
  # timers (scripts/test.sh gives ctest a slot more than the cores for it).
  set_tests_properties(sanitize_build PROPERTIES LABELS "sanitize;fuzz" TIMEOUT 3600 RESOURCE_LOCK cas_compile
                       COST 10000 FIXTURES_SETUP cas_sanitize_tree)
  # The leak suppressions (tests/sanitize/lsan.supp) in force, and only for what they name.
  add_test(NAME sanitize_lsan_suppression COMMAND ${CAS_SAN}/lsan_suppression.sh)
  set_tests_properties(sanitize_lsan_suppression PROPERTIES LABELS "sanitize;fuzz" TIMEOUT 120)
  add_test(NAME sanitize_unit COMMAND ${CAS_SAN}/unit.sh ${CAS_SANITIZE_TREE})
  set_tests_properties(sanitize_unit PROPERTIES LABELS sanitize TIMEOUT 1800 RUN_SERIAL TRUE
                       FIXTURES_REQUIRED cas_sanitize_tree)
  if(CAS_BUILD_DDS)
    # new_delete_type_mismatch=0: libfastrtps 2.9.1 itself deletes its
    # StatisticsWriterImpl / StatisticsReaderImpl with the wrong size at
    # shutdown (inside the library, not in this project); every other check stays on.
    add_test(NAME sanitize_e2e_paper COMMAND ${CMAKE_COMMAND} -E env
             ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=1:new_delete_type_mismatch=0
             UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
             LSAN_OPTIONS=suppressions=${CAS_SAN}/lsan.supp:print_suppressions=0
             ${CMAKE_CURRENT_SOURCE_DIR}/e2e/dds_e2e.sh ${CAS_SANITIZE_TREE} paper)
    set_tests_properties(sanitize_e2e_paper PROPERTIES LABELS "sanitize;dds;e2e" TIMEOUT 300 RUN_SERIAL TRUE
                         FIXTURES_REQUIRED cas_sanitize_tree)
  endif()
  set(CAS_FUZZ_SECONDS 20 CACHE STRING "seconds each fuzz target runs in ctest")
  set(cas_fuzz_targets fuzz_scenario_yaml fuzz_scenario_set fuzz_channel_csv)
  if(CAS_BUILD_DDS)
    list(APPEND cas_fuzz_targets fuzz_messages)
  endif()
  foreach(t ${cas_fuzz_targets})
    add_test(NAME ${t} COMMAND ${CAS_SAN}/fuzz.sh ${CAS_SANITIZE_TREE} ${t} ${CAS_FUZZ_SECONDS})
    set_tests_properties(${t} PROPERTIES LABELS fuzz TIMEOUT 300 FIXTURES_REQUIRED cas_sanitize_tree)
  endforeach()
endif()

# ThreadSanitizer (label tsan; docs/package.md): one test builds a TSan tree of
# the programs the DDS end-to-end cases run (tests/sanitize/tsan_tree.sh), the
# others run a few of those cases in it (the nodes run Fast DDS callbacks on
# several threads); any report not suppressed by tests/sanitize/tsan.supp fails.
if(CAS_SANITIZE_TESTS AND NOT CAS_SANITIZE AND CAS_BUILD_DDS)
  set(CAS_TSAN_TREE ${PROJECT_BINARY_DIR}/tsan-tree CACHE PATH "where the tsan tests build the ThreadSanitizer tree")
  set(cas_tsan ${CMAKE_CURRENT_SOURCE_DIR}/sanitize)
  add_test(NAME tsan_build COMMAND ${cas_tsan}/tsan_tree.sh ${PROJECT_BINARY_DIR} ${CAS_TSAN_TREE})
  set_tests_properties(tsan_build PROPERTIES LABELS tsan TIMEOUT 1800 RESOURCE_LOCK cas_compile COST 9000
                       FIXTURES_SETUP cas_tsan_tree)
  foreach(c dds_e2e:paper dds_e2e:kill_robot dds_e2e:malformed dds_e2e:interrupt fault_e2e:pause)
    string(REPLACE ":" ";" c "${c}")
    list(GET c 0 script)
    list(GET c 1 case)
    add_test(NAME tsan_${script}_${case} COMMAND ${cas_tsan}/tsan_e2e.sh ${CAS_TSAN_TREE} ${script}.sh ${case})
    set_tests_properties(tsan_${script}_${case} PROPERTIES LABELS "tsan;dds;e2e" TIMEOUT 300 RUN_SERIAL TRUE
                         FIXTURES_REQUIRED cas_tsan_tree)
  endforeach()
endif()

# The CMake package (tests/package/package_test.sh, label package): install
# into a temporary prefix, build and run a find_package(cas) consumer against
# it, run the installed programs away from the source tree.
if(CAS_INSTALL AND NOT CAS_SANITIZE)
  add_test(NAME package_install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/package_test.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(package_install PROPERTIES LABELS package TIMEOUT 300)
endif()

# The docker-compose deployment on a real engine (label docker): the setup
# starts an engine (the running one, else a private dockerd) and builds the
# image once (cold about 13 min on 2 cores, cached about 1 min); every case
# runs against it; the cleanup removes what the cases made and stops a
# private engine. Skipped (77) without an engine when not root.
add_test(NAME docker_setup COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docker/docker_e2e.sh ${PROJECT_BINARY_DIR} setup)
set_tests_properties(docker_setup PROPERTIES FIXTURES_SETUP docker LABELS docker TIMEOUT 2700 COST 8000
                     SKIP_RETURN_CODE 77)
foreach(case paper discovery kill team8 secure)
  add_test(NAME docker_e2e_${case} COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docker/docker_e2e.sh ${PROJECT_BINARY_DIR} ${case})
  set_tests_properties(docker_e2e_${case} PROPERTIES FIXTURES_REQUIRED docker LABELS docker TIMEOUT 400 RUN_SERIAL TRUE
                       SKIP_RETURN_CODE 77)
endforeach()
add_test(NAME docker_cleanup COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/docker/docker_e2e.sh ${PROJECT_BINARY_DIR} cleanup)
set_tests_properties(docker_cleanup PROPERTIES FIXTURES_CLEANUP docker LABELS docker TIMEOUT 300 SKIP_RETURN_CODE 77)

# The manual's links: every relative link and #anchor of README.md,
# CHANGELOG.md, dds/README.md and docs/*.md resolves (tests/tools/check_links.py).
add_test(NAME docs_links COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/check_links.py --root ${PROJECT_SOURCE_DIR})
set_tests_properties(docs_links PROPERTIES LABELS docs TIMEOUT 60)

# The planner hook of the Python module (robot_agent/callback_planner.hpp).
cas_test(test_callback_planner)

# Studies: sweeps, resume, shards and merge (sim/study.hpp).
cas_test(test_study)

# A study on a real Slurm (tests/tools/slurm_study.sh): a one-node cluster on
# localhost started and stopped by the test, the array and merge jobs of
# scripts/slurm/study.sbatch, the merge compared with one machine (skipped,
# exit 77, without slurm-wlm and munge).
add_test(NAME slurm_study COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/slurm_study.sh ${PROJECT_BINARY_DIR})
set_tests_properties(slurm_study PROPERTIES LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)

# The Kubernetes recipe of a sharded study (docker/k8s/study-job.yaml): its
# Jobs checked, and its pods' commands run without Kubernetes.
add_test(NAME k8s_study_manifest COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/k8s_manifest.py ${PROJECT_BINARY_DIR})
set_tests_properties(k8s_study_manifest PROPERTIES LABELS deploy SKIP_RETURN_CODE 77 TIMEOUT 120)

# A study killed from outside (kill -9) at several moments and started again
# ends with the tables of an uninterrupted one (tests/tools/study_kill.sh).
add_test(NAME study_kill COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/study_kill.sh ${PROJECT_BINARY_DIR})
set_tests_properties(study_kill PROPERTIES LABELS study TIMEOUT 120)

# A distributed run repeated by cas_sim from the base station's scenario.yaml
# (tests/tools/distributed_rerun.sh; skipped, 77, while the base station does
# not write it).
if(CAS_BUILD_DDS)
  add_test(NAME distributed_rerun COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/tools/distributed_rerun.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(distributed_rerun PROPERTIES LABELS "dds;e2e;study" SKIP_RETURN_CODE 77 TIMEOUT 180 RUN_SERIAL TRUE)
endif()
