# launch/export.py / tb3rl-export: a checkpoint's greedy policy for a robot or another runtime.
# Schema: tb3rl/config.py (ExportConfig).  format=torchscript | onnx (pip install 'tb3rl[export]')
defaults:
  - export_schema
  - override hydra/job_logging: tb3rl  # run.log never through a link (conf/hydra/job_logging)
  - _self_

hydra:
  output_subdir: null  # tb3rl saves .hydra/ itself once the job accepts its folder
  run:
    dir: outputs/exports/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  job:
    name: export  # the log file's name, whichever program started it
