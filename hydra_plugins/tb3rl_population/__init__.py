"""tb3rl's Hydra launcher: a sweep's jobs that differ only in seed (and DQN/DDQN) train as one population."""
