"""Committed default models (ONNX + manifests), shipped as package data."""
