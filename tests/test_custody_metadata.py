"""Every metadata value of a verified.onnx is re-derived on load; `inspect` states the verdict."""

from __future__ import annotations

import onnx
import pytest
from test_custody import CASE, _bump_weight, _copy, _set_prop, _tamper_onnx, pipeline  # noqa: F401

from pinstt.certify.custody import DERIVED_KEYS, PROVENANCE_KEYS
from pinstt.commands.cli import main
from pinstt.deploy.model import TubeModel
from pinstt.errors import CertificateError


def _add_prop(key: str, value: str):  # noqa: ANN202
    def edit(model: onnx.ModelProto) -> None:
        onnx.helper.set_model_props(model, {**{p.key: p.value for p in model.metadata_props},
                                            key: value})
    return edit


def _drop_prop(key: str):  # noqa: ANN202
    def edit(model: onnx.ModelProto) -> None:
        kept = {p.key: p.value for p in model.metadata_props if p.key != key}
        del model.metadata_props[:]
        onnx.helper.set_model_props(model, kept)
    return edit


EDITS = {
    "signal_names": _set_prop("signal_names", "y,x"),
    "horizon": _set_prop("horizon", "1000.0"),
    "t_final": _set_prop("t_final", "1000.0"),
    "tolerance": _set_prop("tolerance", "1.0"),
    "L_c": _set_prop("L_c", "0.001"),
    "L_r": _set_prop("L_r", "0.001"),
    "tracking": _set_prop("tracking", "proven (feedforward law, dt 0.01 s)"),
    "tracking_passed": _add_prop("tracking_passed", "true"),  # a verdict this case lacks
    "float32_error_bound": _set_prop("float32_error_bound", "0.0"),
    "case_path": _set_prop("case_path", "/elsewhere/case.yaml"),
    "tube_sha256": _set_prop("tube_sha256", "0" * 64),
    "unknown key": _add_prop("max_speed", "100"),
    "dropped key": _drop_prop("tolerance"),
}


@pytest.mark.parametrize("edit", list(EDITS.values()), ids=list(EDITS))
def test_edited_metadata_is_never_certified(pipeline, tmp_path, capsys, edit) -> None:  # noqa: F811
    d = _copy(pipeline, tmp_path)
    bad = _tamper_onnx(d / "verified.onnx", d / "bad.onnx", edit)
    with pytest.raises(CertificateError):
        TubeModel(bad, case=d / f"{CASE}.yaml")
    code = main(["inspect", str(bad), "--case", str(d / f"{CASE}.yaml")])
    out = capsys.readouterr()
    assert code == 4, out
    assert "custody: REFUSED" in out.out and "Traceback" not in out.err


def test_certified_model_exposes_the_rederived_values(pipeline) -> None:  # noqa: F811
    model = TubeModel(pipeline / "verified.onnx", case=pipeline / f"{CASE}.yaml")
    assert model.certified and model.signal_names == ("x", "y")
    assert set(model.metadata) <= set(DERIVED_KEYS + PROVENANCE_KEYS)
    assert float(model.metadata["float32_error_bound"]) == model.float32_bound
    assert model.t_final == float(model.metadata["horizon"])


def test_inspect_states_the_custody_verdict(pipeline, tmp_path, capsys) -> None:  # noqa: F811
    d = _copy(pipeline, tmp_path)
    assert main(["inspect", str(d / "verified.onnx")]) == 0
    assert "custody: consistent" in capsys.readouterr().out  # and says: NOT re-derived
    assert main(["inspect", str(d / "verified.onnx"), "--case", str(d / f"{CASE}.yaml")]) == 0
    assert f"custody: CERTIFIED for {d / f'{CASE}.yaml'}" in capsys.readouterr().out
    for name, edit in (("claims", _set_prop("certified", "false")), ("graph", _bump_weight),
                       ("dim", _set_prop("t_final", "99.0"))):
        bad = _tamper_onnx(d / "verified.onnx", d / f"{name}.onnx", edit)
        code = main(["inspect", str(bad)])  # no case needed to see these
        out = capsys.readouterr()
        assert code == 4, (name, out)
        assert "custody: REFUSED" in out.out and "Traceback" not in out.err
