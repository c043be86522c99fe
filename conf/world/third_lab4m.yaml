# The first reconstruction of the paper's unpublished third world (paper-facts section 5), from
# the same lab's 4 m worlds: thin walls, five white boxes, start near a corner. The default
# `third` (third.yaml) replaced it; this file keeps the runs published on it reproducible
# (docs/results/full/ and docs/results/paper_short/report.md were trained here, under the name `third`).
name: third_lab4m
description: "4.1 m arena with five boxes in the middle; the robot starts near the (0, 0) corner."
arena: {x: [0.0, 4.1], y: [-4.1, 0.0]}
paper_episodes: 5000  # the paper's training budget here
start: {x: 0.5, y: -0.5, yaw_deg: 0.0}
goal_region: {x: [0.25, 3.75], y: [-3.75, -0.25]}
test_goals: [[0.5, -3.5], [3.5, -3.5], [3.5, -0.5], [2.7, -2.0]]
obstacles:
  - {kind: segment, start: [0.0, 0.0], end: [4.1, 0.0]}
  - {kind: segment, start: [4.1, 0.0], end: [4.1, -4.1]}
  - {kind: segment, start: [4.1, -4.1], end: [0.0, -4.1]}
  - {kind: segment, start: [0.0, -4.1], end: [0.0, 0.0]}
  - {kind: box, center: [2.059, -2.193], size: [1.2, 0.4], yaw_deg: -43}
  - {kind: box, center: [1.957, -1.708], size: [0.95, 0.4], yaw_deg: -132}
  - {kind: box, center: [1.922, -2.707], size: [0.55, 0.4], yaw_deg: 49}
  # paper-facts gives x = 0.30, which pokes 3.5 cm through the x = 0 wall; moved flush to it.
  - {kind: box, center: [0.336, -2.183], size: [0.55, 0.4], yaw_deg: -46}
  - {kind: box, center: [3.27, -1.877], size: [0.24, 0.24]}
