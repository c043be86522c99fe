# @package _global_
# ROBOTIS's curriculum: one agent trained on stages 1, 2, 3 and 4 (ROS 2 geometry) in turn, the paper's
# 5000 episodes each; each stage is a run folder with its own test protocol (tb3rl/training/curriculum.py
# says what carries over between stages: networks, optimiser, epsilon; not the replay buffer).
#   python launch/run.py +experiment=robotis_curriculum seed=1                 # one agent, stage 1 to 4
#   python launch/run.py +experiment=robotis_curriculum algo=dqn,ddqn seed=1..5 multirun   # one population
#   python launch/run.py +experiment=robotis_curriculum hydra.run.dir=D resume=true  # go on where it stopped
defaults:
  - override /world: robotis_stage4  # what the job's own config names: the curriculum's last world
  - _self_

curriculum:
  worlds: [robotis_stage1, robotis_stage2, robotis_stage3, robotis_stage4]
  episodes: [5000, 5000, 5000, 5000]

train:
  progress: false
  eval_every_episodes: 500  # each stage's test protocol along the way (own RNG stream: training is unchanged)
