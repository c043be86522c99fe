# ROBOTIS turtlebot3_machine_learning stage 1, ROS 2 (jazzy/main): the turtlebot3_dqn_world arena,
# empty (../shared/reference/robotis-stages.md). The ROS 1 stage 1 is the paper's `first` world.
name: robotis_stage1
description: "ROBOTIS stage 1 (ROS 2): an empty 5 m square arena, walls 0.15 m thick centred at +-2.425 m."
arena: {x: [-2.5, 2.5], y: [-2.5, 2.5]}
start: {x: 0.0, y: 0.0, yaw_deg: 0.0}
goal_region: {x: [-2.1, 2.0], y: [-2.1, 2.0]}  # ROBOTIS's randrange(-21, 21) / 10 on both axes
# ROBOTIS has no test protocol: the four diagonal goals, as the paper's worlds place theirs, here behind
# stage 2's cylinders (so that stages 1-3 share one protocol)
test_goals: [[-1.8, 1.8], [-1.8, -1.8], [1.8, -1.8], [1.8, 1.8]]
obstacles:
  - {kind: box, center: [0.0, 2.425], size: [5.0, 0.15]}
  - {kind: box, center: [0.0, -2.425], size: [5.0, 0.15]}
  - {kind: box, center: [2.425, 0.0], size: [0.15, 5.0]}
  - {kind: box, center: [-2.425, 0.0], size: [0.15, 5.0]}
