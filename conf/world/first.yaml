# ROBOTIS turtlebot3_stage_1: an empty 4 m square arena (paper-facts section 5).
name: first
description: "Empty square arena, walls 4 m long and 0.15 m thick centred at +-1.925 m (ROBOTIS stage 1)."
arena: {x: [-2.0, 2.0], y: [-2.0, 2.0]}
paper_episodes: 3000  # the paper's training budget here
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-1.65, 1.65], y: [-1.65, 1.65]}
test_goals: [[-1.5, 1.5], [-1.5, -1.5], [1.5, -1.5], [1.5, 1.5]]
obstacles:
  - {kind: box, center: [0.0, 1.925], size: [4.0, 0.15]}
  - {kind: box, center: [0.0, -1.925], size: [4.0, 0.15]}
  - {kind: box, center: [1.925, 0.0], size: [0.15, 4.0]}
  - {kind: box, center: [-1.925, 0.0], size: [0.15, 4.0]}
