? [a, b]
: 1
seed: 1
seed: 2
