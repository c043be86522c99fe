# launch/drive.py / tb3rl-drive: a trained policy on a TurtleBot3 over ROS 2 (pip install 'tb3rl[robot]').
# Schema: tb3rl/bridge/config.py (DriveConfig). DDS stays on loopback until dds.interface names a network.
defaults:
  - drive_schema
  - override hydra/job_logging: tb3rl  # run.log never through a link (conf/hydra/job_logging)
  - _self_

hydra:
  output_subdir: null  # tb3rl saves .hydra/ itself once the job accepts its folder
  run:
    dir: outputs/drives/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  job:
    name: drive
