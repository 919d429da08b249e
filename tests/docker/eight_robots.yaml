# The paper's setting (every key not given has the paper's value, see the
# README) with a team of 8 robots, for the docker-compose test of
# docker/compose_for.sh (tests/docker/docker_e2e.sh team8). Short run.
steps: 60
robots:
  - start_m: [5, 5]
  - start_m: [25, 5]
  - start_m: [15, 27]
  - start_m: [3, 15]
  - start_m: [27, 15]
  - start_m: [15, 3]
  - start_m: [5, 25]
  - start_m: [25, 25]
