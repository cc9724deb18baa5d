"""pinstt: STL task specifications -> verified spatiotemporal tubes -> input-bounded control.

The public library (docs/api.md); every name but the errors is imported on first use, so
``import pinstt`` stays light (no numpy, onnxruntime or torch until a name needs them).
"""

#: bumped whenever an artifact format changes (pinstt.files.artifacts.FORMAT_VERSIONS;
#: CHANGELOG.md)
__version__ = "0.2.0"

from pinstt.errors import PinsttError  # noqa: E402

#: public name -> the module that defines it (imported when the name is first used)
_LAZY = {
    # the task: a spec and its settings
    "parse": "pinstt.stl.parser",
    "parse_file": "pinstt.stl.parser",
    "load_case": "pinstt.case.config",
    # robustness of sampled signals
    "robustness": "pinstt.stl.semantics",
    "robustness_signal": "pinstt.stl.semantics",
    # the verified tube and the controller that tracks it
    "TubeModel": "pinstt.deploy.model",
    "controller_for_case": "pinstt.sim.scenario",
    "TwoStageController": "pinstt.control.controller",
    "OnlineController": "pinstt.deploy.online",
    "TubeSample": "pinstt.control.loop",
    "Measurement": "pinstt.control.loop",
    # artifact readers
    "load_certificate": "pinstt.certify.certificate",
    "load_tube": "pinstt.tube.store",
    "read_json": "pinstt.files.artifacts",
    "read_topics": "pinstt.sim.mcap_log",
    "read_metadata": "pinstt.sim.mcap_log",
}

__all__ = ["PinsttError", "__version__", *_LAZY]


def __getattr__(name: str):
    """Import a public name from its module on first use."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'pinstt' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
