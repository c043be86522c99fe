# ROBOTIS stage 3, ROS 2 (jazzy/main): stage 2's cylinders turning as a group about the centre,
# yaw = 2 pi fmod(t, 80) / 80: once in 80 s, counter-clockwise.
name: robotis_stage3
description: "ROBOTIS stage 3 (ROS 2): stage 2's four cylinders turning about the centre once in 80 s."
arena: {x: [-2.5, 2.5], y: [-2.5, 2.5]}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-2.1, 2.0], y: [-2.1, 2.0]}
test_goals: [[-1.8, 1.8], [-1.8, -1.8], [1.8, -1.8], [1.8, 1.8]]  # robotis_stage1.yaml
# the cylinders keep turning between ROBOTIS's episodes: each episode starts at a uniform phase of the turn
motion_start_s: [0.0, 80.0]
obstacles:
  - {kind: box, center: [0.0, 2.425], size: [5.0, 0.15]}
  - {kind: box, center: [0.0, -2.425], size: [5.0, 0.15]}
  - {kind: box, center: [2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-2.425, 0.0], size: [0.15, 5.0]}
  # rate: 2 pi / 80 rad/s
  - {kind: circle, center: [1.0, 1.0], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.07853981633974483}}
  - {kind: circle, center: [1.0, -1.0], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.07853981633974483}}
  - {kind: circle, center: [-1.0, 1.0], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.07853981633974483}}
  - {kind: circle, center: [-1.0, -1.0], radius: 0.15, motion: {kind: rotate, about: [0.0, 0.0], rate: 0.07853981633974483}}
