# ROBOTIS stage 4, ROS 2 (jazzy/main): the 5 m arena, seven 1 m inner walls (inner_walls/model.sdf,
# 0.15 m thick as the arena's) and two cylinders looping world-frame waypoints at 0.1 m/s.
name: robotis_stage4
description: "ROBOTIS stage 4 (ROS 2): the 5 m arena, seven inner walls, two cylinders looping waypoints at 0.1 m/s."
arena: {x: [-2.5, 2.5], y: [-2.5, 2.5]}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-2.1, 2.0], y: [-2.1, 2.0]}
# ROBOTIS's stage 4 training goals: one of these, uniformly
goals:
  repeat: true
  points: [[1.0, 0.0], [2.0, -1.5], [0.0, -2.0], [2.0, 1.5], [0.5, 2.0], [-1.5, 2.1], [-2.0, 0.5], [-2.0, -0.5], [-1.5, -2.0], [-0.5, -1.0], [2.0, -0.5], [-1.0, -1.0]]
# one goal a quadrant from ROBOTIS's stage 4 goal list, the farthest from the start in each
test_goals: [[2.0, 1.5], [-1.5, 2.1], [-1.5, -2.0], [2.0, -1.5]]
# the loops take 122.6 s and 173.2 s: an episode starts anywhere in 600 s of their motion
motion_start_s: [0.0, 600.0]
obstacles:
  - {kind: box, center: [0.0, 2.425], size: [5.0, 0.15]}
  - {kind: box, center: [0.0, -2.425], size: [5.0, 0.15]}
  - {kind: box, center: [2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-2.0, -1.5], size: [1.0, 0.15]}
  - {kind: box, center: [-0.5, -2.0], size: [1.0, 0.15], yaw_deg: -90}
  - {kind: box, center: [1.0, -1.0], size: [1.0, 0.15], yaw_deg: 90}
  - {kind: box, center: [1.2, 1.9], size: [1.0, 0.15], yaw_deg: -90}
  - {kind: box, center: [1.9, 0.4], size: [1.0, 0.15]}
  - {kind: box, center: [-0.5, 1.5], size: [1.0, 0.15]}
  - {kind: box, center: [-1.2, 0.092], size: [1.0, 0.15], yaw_deg: -90}
  - kind: circle
    center: [2.0, 2.0]
    radius: 0.12
    motion:
      kind: waypoints
      speed: 0.1
      points: [[1.5, 1.0], [-1.5, 1.0], [-1.7, -1.0], [-1.5, 1.0], [1.5, 1.0], [2.0, 2.0]]
  - kind: circle
    center: [-2.0, -2.0]
    radius: 0.12
    motion:
      kind: waypoints
      speed: 0.1
      points: [[-1.3, -1.8], [0.5, 2.0], [-2.0, 1.5], [1.5, -0.2], [1.5, -2.0], [0.0, -1.5], [-0.5, -1.0], [-1.0, -1.5], [-1.5, -1.9], [-2.0, -2.0]]
