# The simulation of Sec. V of the paper (Ghaffarkhah & Mostofi).
# Values the paper gives are marked (paper); the rest are choices the paper
# leaves open, each documented here.
seed: 1
steps: 150                    # horizon: not given; Fig. 5 shows ~150 steps
workspace:                    # not given: 30 m x 30 m, 0.5 m cells (60 x 60)
  width_m: 30
  height_m: 30
  cell_m: 0.5
base_station:
  position_m: [15, 15]        # not given: the centre of the workspace
targets:
  density: 0.05               # not given: 5 % of cells hold a target
prior: 0.5                    # pi_0 (paper)
robots:                       # 3 robots (paper); starts not given: outside the
  - start_m: [5, 5]           # ~8 m connected radius, so they must find the link
  - start_m: [25, 5]
  - start_m: [15, 27]
motion:
  d_max_m: 2.0                # (paper)
sensing:
  A: 5.0                      # (paper)
  nu: 0.5                     # (paper)
  epsilon: 1.0                # (paper)
  range_m: 3.0                # d_sen (paper)
channel:
  K_db: -40                   # (paper)
  n_pl: 2.0                   # (paper)
  xi_db: 4.0                  # (paper)
  beta_m: 4.0                 # (paper), the 1/e decorrelation distance
  omega_db: 1.9975            # (paper)
  noise_db: -80               # sigma_th^2 (paper)
  snr_threshold_db: 22        # (paper)
  min_distance_m: 0.1         # path loss floor at the base station: not given
assessment:
  prior_fraction: 0.01        # 1 % a-priori channel samples (paper)
  share_measurements: false   # not given: each robot learns from its own reports
  estimate_parameters: true   # the robots estimate theta, xi, beta, omega
  neighbourhood: 24           # nearest samples used for kriging
  max_trend_samples: 512      # samples in the GLS trend fit (the first ones)
planner:
  strategy: comm_aware        # eq. 15
