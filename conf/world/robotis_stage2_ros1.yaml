# ROBOTIS stage 2, ROS 1 (turtlebot3_stage_2.world): the paper's `second` world, the same walls and cylinders.
# An alias, not a copy: runs in it are runs in `second` (tb3rl/worlds.py: load_world).
defaults:
  - second
