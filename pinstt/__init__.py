"""pinstt: STL task specifications -> verified spatiotemporal tubes -> input-bounded control."""

#: bumped whenever an artifact format changes (pinstt.artifacts.FORMAT_VERSIONS; CHANGELOG.md)
__version__ = "0.2.0"

from pinstt.errors import PinsttError  # noqa: E402

__all__ = ["PinsttError", "__version__", "TubeModel"]


def __getattr__(name: str):
    """Lazy access to the ONNX tube loader, so importing pinstt stays light."""
    if name == "TubeModel":
        from pinstt.tube.model import TubeModel

        return TubeModel
    raise AttributeError(name)
