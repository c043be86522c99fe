# torchrl's EGreedyModule schedule: linear from 1 to 0.05 over 10k learning steps.
schedule: linear
eps_init: 1.0
eps_end: 0.05
annealing_steps: 10000
