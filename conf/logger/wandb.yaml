# @package logger
# The CSV files and a Weights & Biases run (pip install wandb), offline unless you set
# logger.options.offline=false; options: torchrl's WandbLogger keyword arguments.
backend: wandb
options:
  project: tb3rl
  offline: true
