"""Bundled ONNX keypoint models (data only; see README.md and PROVENANCE.json)."""
