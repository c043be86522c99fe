# The authors' released network, the schema's defaults (tb3rl/config.py, NetworkConfig):
# Linear(26,256)-ReLU-Linear(256,256)-ReLU-Dropout(0.2)-Linear(256,5). Nothing to change.
