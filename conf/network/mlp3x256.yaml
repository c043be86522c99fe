# The paper text: "three fully-connected neural network layers with 256 nodes", no dropout.
hidden_sizes: [256, 256, 256]
dropout: 0.0
