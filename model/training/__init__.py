"""Training the model (torch): networks, FK, losses, data, training, export, evaluation."""
