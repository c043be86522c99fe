# Prioritised replay (Schaul et al. 2016), a TorchRL PrioritizedSampler a member: priorities from the
# TD errors, replay_buffer.alpha and .beta from the schema. Seeded from the run and checkpointed
# with its priorities.
prioritized: true
