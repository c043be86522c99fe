# No epsilon-greedy: the greedy action always (network=noisy explores through its noisy layers).
eps_init: 0.0
eps_end: 0.0
