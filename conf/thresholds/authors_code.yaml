# @package env
# The authors' released code (which produced the paper's Table 1): 0.35 m goal, 0.18 m collision.
goal_radius: 0.35
collision_distance: 0.18
