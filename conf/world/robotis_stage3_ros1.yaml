# ROBOTIS stage 3, ROS 1 (turtlebot3_stage_3.world): the paper's `second` world with its four cylinders
# turning as a group about the centre at 0.5 rad/s.
name: robotis_stage3_ros1
description: "ROBOTIS stage 3 (ROS 1): the second world's cylinders turning about the centre at 0.5 rad/s."
arena: {x: [-2.0, 2.0], y: [-2.0, 2.0]}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
# ROBOTIS's respawnGoal.py for stages 1-3: randrange(-12, 13) / 10 on both axes (a 0.1 m grid), rejected
# within 0.4 m on both axes of the cylinders' starting places or of the start, and within 1 m on both axes
# of the previous goal; the first goal is (0.6, 0)
goal_region: {x: [-1.2, 1.2], y: [-1.2, 1.2]}
goals:
  grid: 0.1
  keep_out:
    - {center: [0.6, 0.6], half: 0.4}
    - {center: [0.6, -0.6], half: 0.4}
    - {center: [-0.6, 0.6], half: 0.4}
    - {center: [-0.6, -0.6], half: 0.4}
    - {center: [0.0, 0.0], half: 0.4}
  min_axis_separation: 1.0
  first: [0.6, 0.0]
test_goals: [[-1.5, 1.5], [-1.5, -1.5], [1.5, -1.5], [1.5, 1.5]]  # the second world's
motion_start_s: [0.0, 12.566370614359172]  # one turn (2 pi / 0.5 s): a uniform phase an episode
obstacles:
  - {kind: box, center: [0.0, 1.925], size: [4.0, 0.15]}
  - {kind: box, center: [0.0, -1.925], size: [4.0, 0.15]}
  - {kind: box, center: [1.925, 0.0], size: [0.15, 4.0]}
  - {kind: box, center: [-1.925, 0.0], size: [0.15, 4.0]}
  - {kind: circle, center: [0.6, 0.6], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.5}}
  - {kind: circle, center: [0.6, -0.6], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.5}}
  - {kind: circle, center: [-0.6, 0.6], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.5}}
  - {kind: circle, center: [-0.6, -0.6], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.5}}
