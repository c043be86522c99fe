# Prioritised replay (Schaul et al. 2016), TorchRL's TensorDictPrioritizedReplayBuffer: priorities
# from the TD errors, replay_buffer.alpha and .beta from the schema (0.6, 0.4). Seeded from the run
# and checkpointed with its priorities. Trains as a population (a TorchRL PrioritizedSampler a member)
# or with train.trainer=single.
prioritized: true
