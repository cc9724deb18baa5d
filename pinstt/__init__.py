"""pinstt: STL task specifications -> verified spatiotemporal tubes -> input-bounded control."""

__version__ = "0.1.0"

from pinstt.errors import PinsttError  # noqa: E402

__all__ = ["PinsttError", "__version__", "TubeModel"]


def __getattr__(name: str):
    """Lazy access to the ONNX tube loader, so importing pinstt stays light."""
    if name == "TubeModel":
        from pinstt.tube.model import TubeModel

        return TubeModel
    raise AttributeError(name)
