# @package env
# The paper's text: goal within 0.25 m, collision when any reading is below 0.12 m.
goal_radius: 0.25
collision_distance: 0.12
