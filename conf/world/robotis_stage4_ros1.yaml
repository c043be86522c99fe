# ROBOTIS stage 4, ROS 1 (turtlebot3_plaza): the 5 m walls and eight 1 m inner walls. Its two moving
# cylinders are left out: their plugin's source (libobstacle_2.so) and step size were not found, so
# their speed is unknown (../shared/reference/robotis-stages.md).
name: robotis_stage4_ros1
description: "ROBOTIS stage 4 (ROS 1): the 5 m plaza with eight inner walls; start at (-0.7, 0)."
arena: {x: [-2.5, 2.5], y: [-2.5, 2.5]}
start: {x: -0.7, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-2.0, 2.0], y: [-2.0, 2.0]}  # the span of the goal list (not drawn from: the list is)
# ROBOTIS's stage 4 training goals: one of these, never the same twice in a row
goals:
  points: [[0.6, 0.0], [1.9, -0.5], [0.5, -1.9], [0.2, 1.5], [-0.8, -0.9], [-1.0, 1.0], [-1.9, 1.1], [0.5, -1.5], [2.0, 1.5], [0.5, 1.8], [0.0, -1.0], [-0.1, 1.6], [-2.0, -0.8]]
# one goal a quadrant from ROBOTIS's stage 4 goal list, the farthest from the start in each
test_goals: [[2.0, 1.5], [-1.9, 1.1], [-2.0, -0.8], [1.9, -0.5]]
obstacles:
  - {kind: box, center: [0.0, 2.425], size: [5.0, 0.15]}
  - {kind: box, center: [0.0, -2.425], size: [5.0, 0.15]}
  - {kind: box, center: [2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-1.937, -1.467], size: [1.0, 0.15]}
  - {kind: box, center: [-0.22, -1.866], size: [1.0, 0.15], yaw_deg: -90}
  - {kind: box, center: [1.195, -1.002], size: [1.0, 0.15], yaw_deg: 90}
  - {kind: box, center: [1.288, 1.93], size: [1.0, 0.15], yaw_deg: -90}
  - {kind: box, center: [1.91128, 0.4632], size: [1.0, 0.15]}
  - {kind: box, center: [0.204, 0.215], size: [1.0, 0.15], yaw_deg: -90}
  - {kind: box, center: [-1.064, 1.548], size: [1.0, 0.15]}
  - {kind: box, center: [-1.502, 0.092], size: [1.0, 0.15], yaw_deg: -90}
