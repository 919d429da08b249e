seed: 3
steps: 10
workspace: {width_m: 10, height_m: 8, cell_m: 0.5}
base_station: {position_m: [5, 4]}
robots: [{start_m: [1, 1]}, {start_m: [9, 7]}]
