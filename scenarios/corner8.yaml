# Eight robots on a 50 m x 40 m workspace, 200 steps, the base station at a
# corner: the horizon planner's heavier case (issue 24), the paper's sensing
# and channel otherwise. The robots start spread over the far side, outside
# the ~8 m connected region around the base, so they must find the link.
seed: 3
steps: 200
workspace: {width_m: 50, height_m: 40, cell_m: 0.5}
base_station: {position_m: [1, 1]}
targets: {density: 0.05}
prior: 0.5
robots:
  - start_m: [45, 35]
  - start_m: [35, 35]
  - start_m: [25, 35]
  - start_m: [15, 35]
  - start_m: [45, 25]
  - start_m: [45, 15]
  - start_m: [30, 22]
  - start_m: [20, 15]
motion: {d_max_m: 2.0}
sensing: {A: 5.0, nu: 0.5, epsilon: 1.0, range_m: 3.0}
channel: {K_db: -40, n_pl: 2.0, xi_db: 4.0, beta_m: 4.0, omega_db: 1.9975,
          noise_db: -80, snr_threshold_db: 22}
assessment: {prior_fraction: 0.01, share_measurements: false, estimate_parameters: true}
planner: {strategy: horizon}
