seed: 18446744073709551615
sensing: {A: 1e6, nu: 0, epsilon: 1e6, range_m: 1e308}
motion: {d_max_m: 2}
