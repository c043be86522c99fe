# @package env
# ROBOTIS turtlebot3_machine_learning, ROS 1 (../shared/reference/robotis-stages.md): goal within
# 0.2 m, collision when any reading is below 0.13 m, 500 steps, 0.15 m/s forward. Its rewards are
# not reproduced: the paper's stay.
goal_radius: 0.2
collision_distance: 0.13
max_steps: 500
linear_velocity: 0.15
