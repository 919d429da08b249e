channel:
  K_db: -40
  n_pl: 2
  xi_db: 4
  beta_m: 4
  omega_db: 2
  noise_db: -80
  snr_threshold_db: 22
  min_distance_m: 0.1
assessment: {prior_fraction: 0.05, share_measurements: true, estimate_parameters: false, neighbourhood: 8, max_trend_samples: 64}
