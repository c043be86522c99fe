# @package env
# ROBOTIS turtlebot3_machine_learning, ROS 2 (../shared/reference/robotis-stages.md): goal within
# 0.20 m, collision when any reading is below 0.15 m, 800 steps, 0.2 m/s forward. Its rewards are
# not reproduced: the paper's stay.
goal_radius: 0.2
collision_distance: 0.15
max_steps: 800
linear_velocity: 0.2
