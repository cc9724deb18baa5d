"""A verified tube at run time: the ONNX model re-checked for its case, the Python controller."""
