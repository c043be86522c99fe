# Uniform sampling from the last replay_buffer.capacity transitions (the authors'): the schema's
# defaults (tb3rl/config.py, ReplayBufferConfig), nothing to change.
