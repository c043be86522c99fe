# launch/evaluate.py: the paper's test protocol on a saved agent. Schema: tb3rl/config.py (EvaluateConfig).
# world=<name> picks a world from conf/world/; without it the agent is tested where it was trained.
defaults:
  - evaluate_schema
  - world: null
  - override hydra/job_logging: tb3rl  # run.log never through a link (conf/hydra/job_logging)
  - _self_

hydra:
  output_subdir: null  # tb3rl saves .hydra/ itself once the job accepts its folder
  run:
    dir: outputs/evaluations/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  job:
    name: evaluate  # the log file's name, whichever program started it
