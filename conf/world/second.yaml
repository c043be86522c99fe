# ROBOTIS turtlebot3_stage_2: stage 1 plus four static cylinders (paper-facts section 5).
name: second
description: "Stage 1 arena plus four cylinders of radius 0.15 m at (+-0.6, +-0.6) (ROBOTIS stage 2)."
arena: {x: [-2.0, 2.0], y: [-2.0, 2.0]}
paper_episodes: 5000  # the paper's training budget here
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-1.65, 1.65], y: [-1.65, 1.65]}
test_goals: [[-1.5, 1.5], [-1.5, -1.5], [1.5, -1.5], [1.5, 1.5]]
obstacles:
  - {kind: box, center: [0.0, 1.925], size: [4.0, 0.15]}
  - {kind: box, center: [0.0, -1.925], size: [4.0, 0.15]}
  - {kind: box, center: [1.925, 0.0], size: [0.15, 4.0]}
  - {kind: box, center: [-1.925, 0.0], size: [0.15, 4.0]}
  - {kind: circle, center: [0.6, 0.6], radius: 0.15}
  - {kind: circle, center: [0.6, -0.6], radius: 0.15}
  - {kind: circle, center: [-0.6, 0.6], radius: 0.15}
  - {kind: circle, center: [-0.6, -0.6], radius: 0.15}
