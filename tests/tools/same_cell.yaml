# Two robots that start and stay on one cell next to the base station
# (comm_only: each keeps the best link it has): the case of Fig. 4 where one
# robot's end marker lies on another's and both near the base station's star
# (tests/tools/test_figures.py).
seed: 1
steps: 12
workspace: {width_m: 10, height_m: 10, cell_m: 0.5}
base_station: {position_m: [5, 5]}
targets: {density: 0.05}
prior: 0.5
robots:
  - start_m: [5.25, 5.25]
  - start_m: [5.25, 5.25]
motion: {d_max_m: 2.0}
sensing: {A: 5.0, nu: 0.5, epsilon: 1.0, range_m: 3.0}
channel: {K_db: -40, n_pl: 2.0, xi_db: 4.0, beta_m: 4.0, omega_db: 1.9975,
          noise_db: -80, snr_threshold_db: 22}
assessment: {prior_fraction: 0.01, share_measurements: false, estimate_parameters: true}
planner: {strategy: comm_only}
