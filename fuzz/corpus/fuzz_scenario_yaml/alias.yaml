base: &b {position_m: [1, 2]}
base_station: *b
