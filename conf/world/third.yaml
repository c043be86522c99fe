# The paper's third world was not published. This is the log-consistent layout of paper-facts
# section 5: fitted so that the authors' own Gazebo-trained networks, run here with their
# thresholds and test protocol, reproduce their published per-goal test logs. It is evidence
# about where the walls and two boxes were, not the authors' file. Against the first
# reconstruction (third_lab4m.yaml, where the published runs of docs/results/full were trained):
# the walls sit 0.1 m closer to the start on the north and west (the same 4.1 m square shifted by
# (+0.1, -0.1)), one box moves 0.15 m west and north and turns 7.5 deg, the small box moves
# 0.15 m west. Start, goal region, test goals and the other three boxes are unchanged.
name: third
description: "4.1 m walled square with five boxes in the middle; the robot starts near the north-west corner."
arena: {x: [0.0, 4.2], y: [-4.2, 0.0]}  # the bounds of the shifted walls
paper_episodes: 5000  # the paper's training budget here
start: {x: 0.5, y: -0.5, yaw_deg: 0.0}
goal_region: {x: [0.25, 3.75], y: [-3.75, -0.25]}  # 0.15 m from the west and north walls
test_goals: [[0.5, -3.5], [3.5, -3.5], [3.5, -0.5], [2.7, -2.0]]
obstacles:
  - {kind: segment, start: [0.1, -0.1], end: [4.2, -0.1]}
  - {kind: segment, start: [4.2, -0.1], end: [4.2, -4.2]}
  - {kind: segment, start: [4.2, -4.2], end: [0.1, -4.2]}
  - {kind: segment, start: [0.1, -4.2], end: [0.1, -0.1]}
  - {kind: box, center: [2.059, -2.193], size: [1.2, 0.4], yaw_deg: -43}
  - {kind: box, center: [1.807, -1.558], size: [0.95, 0.4], yaw_deg: -124.5}
  - {kind: box, center: [1.922, -2.707], size: [0.55, 0.4], yaw_deg: 49}
  # as in third_lab4m: flush with x = 0 (paper-facts' 0.30 would poke out of the arena's bounds);
  # it crosses the west wall at x = 0.1, as boxes may in Gazebo
  - {kind: box, center: [0.336, -2.183], size: [0.55, 0.4], yaw_deg: -46}
  - {kind: box, center: [3.12, -1.877], size: [0.24, 0.24]}
