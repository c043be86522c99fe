# torchrl's EGreedyModule schedule: linear from eps_init (1) to eps_end (0.05) over
# annealing_steps (10k) learning steps, the schema's defaults (tb3rl/config.py, ExplorationConfig).
schedule: linear
