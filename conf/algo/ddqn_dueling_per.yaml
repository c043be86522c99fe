# @package _global_
# Double DQN with a dueling head and prioritised replay, composed of the groups' own options
# (the same as `algo=ddqn network=dueling replay_buffer=prioritized`; the keys those options set,
# the head and the replay's, win over a network= or replay_buffer= choice on the same command line,
# whose other keys, such as network=mlp3x256's layers, still apply).
defaults:
  - /algo/ddqn@algo
  - /network/dueling@network
  - /replay_buffer/prioritized@replay_buffer
  - _self_

algo:
  name: ddqn_dueling_per
