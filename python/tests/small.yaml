# A small scenario for the Python tests: 2 robots on a 15 m x 15 m workspace,
# 40 steps, the base station off centre (about 0.1 s a run).
seed: 3
steps: 40
workspace: {width_m: 15, height_m: 15, cell_m: 0.5}
base_station: {position_m: [4, 10]}
targets: {density: 0.08}
prior: 0.5
robots:
  - start_m: [13, 2]
  - start_m: [12, 13]
motion: {d_max_m: 1.5}
sensing: {A: 5.0, nu: 0.5, epsilon: 1.0, range_m: 2.5}
channel: {K_db: -40, n_pl: 2.0, xi_db: 4.0, beta_m: 3.0, omega_db: 1.9975,
          noise_db: -80, snr_threshold_db: 24}
assessment: {prior_fraction: 0.02}
planner: {strategy: comm_aware}
