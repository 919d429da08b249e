targets:
  positions_m: [[1, 1], [2.5, 3]]
prior: 0.3
planner: {strategy: lawnmower, lane_spacing_m: 2}
