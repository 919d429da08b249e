# The paper's parameters with the base station in a corner and every robot
# starting far outside the connected region (about 8 m around the base): the
# robots must first find the link before their maps count.
seed: 7
steps: 150
workspace: {width_m: 30, height_m: 30, cell_m: 0.5}
base_station: {position_m: [1, 1]}
targets: {density: 0.05}
prior: 0.5
robots:
  - start_m: [25, 25]
  - start_m: [28, 12]
  - start_m: [12, 28]
motion: {d_max_m: 2.0}
sensing: {A: 5.0, nu: 0.5, epsilon: 1.0, range_m: 3.0}
channel: {K_db: -40, n_pl: 2.0, xi_db: 4.0, beta_m: 4.0, omega_db: 1.9975,
          noise_db: -80, snr_threshold_db: 22}
assessment: {prior_fraction: 0.01, share_measurements: false, estimate_parameters: true}
planner: {strategy: comm_aware}
