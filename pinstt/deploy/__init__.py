"""A verified tube at run time: the ONNX model re-checked for its case, the Python controller.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
