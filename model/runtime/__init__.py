"""The model at run time: numpy + onnxruntime only, never torch (the service imports this)."""
