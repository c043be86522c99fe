# @package logger
# The run folder's CSV files only (torchrl's CSVLogger): what launch/report.py and resume read.
backend: csv
