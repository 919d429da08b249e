base_station: &b
  position_m: *b
