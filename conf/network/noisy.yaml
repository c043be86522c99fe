# @package _global_
# The authors' 26-256-256-5 layers as TorchRL NoisyLinear (Fortunato et al. 2018), without dropout:
# exploration comes from the learned noise (new noise after every update), so epsilon-greedy is
# off (exploration/none). The test protocol uses the layers' means and the paper's epsilon 0.1.
# Each member draws its own noise.
defaults:
  - /network/paper@network
  - /exploration/none@exploration
  - _self_

network:
  noisy: true
  dropout: 0.0
