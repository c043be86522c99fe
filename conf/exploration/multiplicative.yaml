# The authors' schedule: epsilon starts at 1, is multiplied by 0.99 at every learning step, floor 0.05.
schedule: multiplicative
eps_init: 1.0
eps_end: 0.05
decay: 0.99
