# The authors' released network: Linear(26,256)-ReLU-Linear(256,256)-ReLU-Dropout(0.2)-Linear(256,5).
hidden_sizes: [256, 256]
activation: relu
dropout: 0.2
