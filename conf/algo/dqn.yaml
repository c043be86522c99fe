# DQN (Mnih et al. 2015) with the authors' settings, all of them the schema's defaults
# (tb3rl/config.py, AlgoConfig): MSE loss, gamma 0.99, hard target copy every 2000 gradient steps and
# at every episode end.
name: dqn
