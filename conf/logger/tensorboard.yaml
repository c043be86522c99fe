# @package logger
# The CSV files and TensorBoard event files in <run>/tensorboard/ (pip install tensorboard):
#   tensorboard --logdir outputs/
backend: tensorboard
