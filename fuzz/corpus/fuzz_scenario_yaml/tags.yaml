seed: !!int 1
steps: !x 3
