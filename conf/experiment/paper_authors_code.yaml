# @package _global_
# The paper's protocol under the thresholds of the authors' code, which produced Table 1
# (0.35 m goal, 0.18 m collision; paper-facts.md section 1), at 10 seeds: 2 algorithms x 3 worlds x 10.
#   python launch/run.py +experiment=paper_authors_code hydra.sweep.dir=D            # all 60 jobs
#   python launch/run.py +experiment=paper_authors_code hydra.sweep.dir=D resume=true  # finish it
#   python launch/run.py +experiment=paper_authors_code world=first hydra.sweep.dir=D  # one world
defaults:
  - paper
  - override /thresholds: authors_code
  - _self_

hydra:
  sweep:
    dir: outputs/sweeps/paper_authors_code/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      seed: 1,2,3,4,5,6,7,8,9,10
