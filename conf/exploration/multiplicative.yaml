# The authors' schedule: epsilon starts at 1, is multiplied by 0.99 at every learning step, floor 0.05:
# the schema's defaults (tb3rl/config.py, ExplorationConfig), nothing to change.
