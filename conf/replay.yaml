# launch/replay.py / tb3rl-replay: a policy run open loop over a recorded rosbag2 folder (MCAP or SQLite).
# Schema: tb3rl/bridge/config.py (ReplayConfig).
defaults:
  - replay_schema
  - override hydra/job_logging: tb3rl
  - _self_

hydra:
  output_subdir: null
  run:
    dir: outputs/replays/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  job:
    name: replay
