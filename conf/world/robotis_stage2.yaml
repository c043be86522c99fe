# ROBOTIS stage 2, ROS 2 (jazzy/main): stage 1 plus four static cylinders at (+-1, +-1).
name: robotis_stage2
description: "ROBOTIS stage 2 (ROS 2): the 5 m arena plus four cylinders of radius 0.15 m at (+-1, +-1)."
arena: {x: [-2.5, 2.5], y: [-2.5, 2.5]}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-2.1, 2.0], y: [-2.1, 2.0]}
test_goals: [[-1.8, 1.8], [-1.8, -1.8], [1.8, -1.8], [1.8, 1.8]]  # behind the cylinders (robotis_stage1.yaml)
obstacles:
  - {kind: box, center: [0.0, 2.425], size: [5.0, 0.15]}
  - {kind: box, center: [0.0, -2.425], size: [5.0, 0.15]}
  - {kind: box, center: [2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-2.425, 0.0], size: [0.15, 5.0]}
  - {kind: circle, center: [1.0, 1.0], radius: 0.15}
  - {kind: circle, center: [1.0, -1.0], radius: 0.15}
  - {kind: circle, center: [-1.0, 1.0], radius: 0.15}
  - {kind: circle, center: [-1.0, -1.0], radius: 0.15}
