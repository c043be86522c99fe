# The main job: train on one world, then evaluate with the paper's test protocol.
# Schema: tb3rl/config.py (RunConfig). Every group below is one file per option.
defaults:
  - run_schema
  - world: first
  - replay_buffer: uniform
  - exploration: multiplicative
  - network: paper  # after exploration: network=noisy turns epsilon-greedy off
  - thresholds: paper
  - logger: csv
  - algo: ddqn  # after the groups above: a named combination (algo/ddqn_dueling_per.yaml) sets their keys
  # sweeps train the jobs that differ only in seed (and DQN/DDQN) as one population process
  # (hydra_plugins/tb3rl_population); hydra/launcher=basic runs one job after another instead
  - override hydra/launcher: population
  - override hydra/job_logging: tb3rl  # run.log never through a link (conf/hydra/job_logging)
  - _self_

seed: 0
device: auto

hydra:
  output_subdir: null  # tb3rl saves .hydra/ itself once the job accepts its folder
  run:
    dir: outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    name: run  # the same job name whichever program (launch/run.py, tb3rl-train) started it
    config:
      override_dirname:
        # resuming a sweep re-uses each job's folder, so its name leaves out resume and what a resume may
        # change without changing the numbers (the thread count: tests/test_population.py)
        exclude_keys: [resume, device, train.progress, train.torch_threads]
