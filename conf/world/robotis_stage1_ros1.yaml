# ROBOTIS stage 1, ROS 1 (turtlebot3_stage_1.world): the paper's `first` world, the same walls.
# An alias, not a copy: runs in it are runs in `first` (tb3rl/worlds.py: load_world).
defaults:
  - first
