# @package logger
# The CSV files and an MLflow run in <run>/mlflow/ (a file store; pip install mlflow).
# options: torchrl's MLFlowLogger keyword arguments (tags, artifact_location, ...).
backend: mlflow
