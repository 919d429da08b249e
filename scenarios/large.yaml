# A large study: 1000 x 1000 cells (500 m x 500 m at 0.5 m) and 16 robots.
# The paper's sensing model and fading statistics; a stronger link budget
# (K_db = -10 dB) gives a connected radius of about 250 m around the central
# base station, so the robots have room to work. 0.1 % a-priori samples
# (1000 cells) keep the channel survey at the paper's scale of samples.
seed: 1
steps: 150
workspace: {width_m: 500, height_m: 500, cell_m: 0.5}
base_station: {position_m: [250, 250]}
targets: {density: 0.05}
prior: 0.5
robots:                       # 16 robots on a ring of radius 180 m
  - start_m: [430.0, 250.0]
  - start_m: [416.3, 318.9]
  - start_m: [377.3, 377.3]
  - start_m: [318.9, 416.3]
  - start_m: [250.0, 430.0]
  - start_m: [181.1, 416.3]
  - start_m: [122.7, 377.3]
  - start_m: [83.7, 318.9]
  - start_m: [70.0, 250.0]
  - start_m: [83.7, 181.1]
  - start_m: [122.7, 122.7]
  - start_m: [181.1, 83.7]
  - start_m: [250.0, 70.0]
  - start_m: [318.9, 83.7]
  - start_m: [377.3, 122.7]
  - start_m: [416.3, 181.1]
motion: {d_max_m: 2.0}
sensing: {A: 5.0, nu: 0.5, epsilon: 1.0, range_m: 3.0}
channel: {K_db: -10, n_pl: 2.0, xi_db: 4.0, beta_m: 4.0, omega_db: 1.9975,
          noise_db: -80, snr_threshold_db: 22}
assessment: {prior_fraction: 0.001, share_measurements: false, estimate_parameters: true}
planner: {strategy: comm_aware}
