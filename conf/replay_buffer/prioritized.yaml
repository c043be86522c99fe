# Prioritised replay (Schaul et al. 2016), TorchRL's TensorDictPrioritizedReplayBuffer: priorities
# from the TD errors, replay_buffer.alpha and .beta from the schema (0.6, 0.4). Seeded from the run
# and checkpointed with its priorities. Trains with the single trainer, one process per seed.
prioritized: true
