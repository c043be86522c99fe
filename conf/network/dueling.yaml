# The authors' hidden layers (26-256-256, ReLU) under a dueling head (Wang et al. 2016): a state
# value and action advantages centred on their mean, TorchRL's DuelingMlpDQNet. No dropout (the
# module has no place for it). Populations stack it (tb3rl/population/stacked.py).
defaults:
  - paper
  - _self_
head: dueling
dropout: 0.0
