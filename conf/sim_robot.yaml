# launch/sim_robot.py / tb3rl-sim-robot: a simulated TurtleBot3 publishing one of our worlds over ROS 2.
# Schema: tb3rl/bridge/config.py (SimRobotConfig). DDS stays on loopback until dds.interface names a network.
defaults:
  - sim_robot_schema
  - world: first
  - override hydra/job_logging: tb3rl
  - _self_

hydra:
  output_subdir: null
  run:
    dir: outputs/sim_robot/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  job:
    name: sim_robot
