"""Chain of custody: a tampered certificate or ONNX never yields or runs as a verified tube."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

from pinstt.case.config import load_case
from pinstt.certify.bounds import prove
from pinstt.certify.falsify import falsify
from pinstt.certify.verify import verify_tube
from pinstt.commands.cli import main
from pinstt.deploy.model import TubeModel
from pinstt.errors import ArtifactError, CertificateError
from pinstt.sim.mcap_log import McapLog  # noqa: F401  (import check: the log module loads)
from pinstt.stl import parse_file
from pinstt.tube.store import load_tube, save_tube

ROOT = Path(__file__).resolve().parents[1]
CASE = "stlfrag-2"  # 2-D, fast to train


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """spec, settings, tube.npz, cert.json and verified.onnx of one case, made once."""
    out = tmp_path_factory.mktemp("custody")
    for ext in ("stl", "yaml"):
        shutil.copy(ROOT / "specs" / f"{CASE}.{ext}", out / f"{CASE}.{ext}")
    yml = out / f"{CASE}.yaml"
    assert main(["sample", "--case", str(yml), "-o", str(out / "c.npz")]) == 0
    assert main(["train", "--case", str(yml), "--collocation", str(out / "c.npz"),
                 "-o", str(out / "tube.npz"), "--quiet"]) == 0
    assert main(["verify", "--case", str(yml), "--tube", str(out / "tube.npz"),
                 "-o", str(out / "cert.json")]) == 0
    assert main(["export", "--case", str(yml), "--tube", str(out / "tube.npz"), "--certificate",
                 str(out / "cert.json"), "-o", str(out / "verified.onnx")]) == 0
    return out


def _copy(pipeline: Path, tmp_path: Path) -> Path:
    """A private copy of the pipeline's files (tests edit them)."""
    for f in pipeline.iterdir():
        if f.is_file():
            shutil.copy(f, tmp_path / f.name)
    return tmp_path


def _export(d: Path, cert: Path, capsys: pytest.CaptureFixture[str], out: str = "x.onnx") -> tuple[int, str]:
    code = main(["export", "--case", str(d / f"{CASE}.yaml"), "--tube", str(d / "tube.npz"),
                 "--certificate", str(cert), "-o", str(d / out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def _edited(d: Path, edit) -> Path:  # noqa: ANN001 - a function editing the JSON dict
    data = json.loads((d / "cert.json").read_text())
    edit(data)
    bad = d / "bad.json"
    bad.write_text(json.dumps(data))
    return bad


def _check(data: dict, name: str) -> dict:
    return next(c for c in data["checks"] if c["name"] == name)


@pytest.mark.parametrize("edit, field", [
    (lambda d: _check(d, "feas2").update(passed=False), "checks[feas2].passed"),
    (lambda d: _check(d, "stl").update(margin=_check(d, "stl")["margin"] + 0.5),
     "checks[stl].margin"),
    (lambda d: d.update(L_c=7.5), "L_c"),
    (lambda d: d.update(tolerance=1e9), "tolerance"),
    (lambda d: d.update(horizon=1e9), "horizon"),
    (lambda d: d.update(horizon=-1), "horizon"),
    (lambda d: d.update(grid_spacing=0.5), "grid_spacing"),
    (lambda d: d["checks"].pop(), "checks"),
    (lambda d: d.update(extra_check={"passed": True}), "extra_check"),
    (lambda d: _check(d, "speed")["detail"].update(cells=1), "checks[speed].detail.cells"),
])
def test_tampered_certificate_never_exports(pipeline, tmp_path, capsys, edit, field) -> None:
    d = _copy(pipeline, tmp_path)
    code, err = _export(d, _edited(d, edit), capsys)
    assert code == 2 and field in err and "re-deriv" in err
    assert not (d / "x.onnx").exists()


def test_garbage_certificates(pipeline, tmp_path, capsys) -> None:
    d = _copy(pipeline, tmp_path)
    rnd = d / "random.json"
    rnd.write_bytes(np.random.default_rng(0).bytes(500))
    for bad in (rnd, d / "c.npz", d / "missing.json", d / "tube.npz"):
        code, err = _export(d, bad, capsys)
        assert code == 2 and str(bad) in err, err
    (d / "list.json").write_text("[1, 2]")
    assert _export(d, d / "list.json", capsys)[0] == 2
    assert not (d / "x.onnx").exists()


def test_claimed_failure_exits_4(pipeline, tmp_path, capsys) -> None:
    d = _copy(pipeline, tmp_path)
    code, err = _export(d, _edited(d, lambda x: x.update(passed=False)), capsys)
    assert code == 4 and "refusing to export" in err and not (d / "x.onnx").exists()


def test_changed_spec_or_settings_after_verify(pipeline, tmp_path, capsys) -> None:
    d = _copy(pipeline, tmp_path)
    stl = d / f"{CASE}.stl"
    stl.write_text(stl.read_text() + "\n# edited\n")
    code, err = _export(d, d / "cert.json", capsys)
    assert code == 2 and "spec" in err and str(stl) in err and "changed" in err
    shutil.copy(pipeline / f"{CASE}.stl", stl)
    yml = d / f"{CASE}.yaml"
    yml.write_text(yml.read_text() + "\n# edited\n")
    code, err = _export(d, d / "cert.json", capsys)
    assert code == 2 and str(yml) in err and "changed" in err
    assert not (d / "x.onnx").exists()


def test_export_metadata_from_rederived_certificate(pipeline) -> None:
    props = {p.key: p.value for p in onnx.load(str(pipeline / "verified.onnx")).metadata_props}
    cert = json.loads((pipeline / "cert.json").read_text())
    assert props["signal_names"] == "x,y" and props["certified"] == "true"
    assert float(props["L_c"]) == cert["L_c"] and float(props["horizon"]) == cert["horizon"]
    assert props["weights_sha256"] == cert["weights_sha256"]
    assert float(props["float32_error_bound"]) <= cert["tolerance"]


# ---------------------------------------------------------------------------- simulate / TubeModel


def _simulate(d: Path, onnx_path: Path, capsys, *extra: str) -> tuple[int, str, Path]:
    mcap = d / "sim" / "nominal.mcap"
    code = main(["simulate", "--case", str(d / f"{CASE}.yaml"), "--tube", str(onnx_path),
                 "--scenario", "nominal", "--rollouts", "1", "-o", str(mcap), *extra])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out + out.err, mcap


def _tamper_onnx(src: Path, dst: Path, edit) -> Path:  # noqa: ANN001
    model = onnx.load(str(src))
    edit(model)
    onnx.save(model, str(dst))
    return dst


def _set_prop(key: str, value: str):  # noqa: ANN202
    def edit(model: onnx.ModelProto) -> None:
        for p in model.metadata_props:
            if p.key == key:
                p.value = value
    return edit


def _bump_weight(model: onnx.ModelProto) -> None:
    init = next(i for i in model.graph.initializer if i.name == "b0")
    arr = onnx.numpy_helper.to_array(init).copy()
    arr[0] += 0.5
    init.CopyFrom(onnx.numpy_helper.from_array(arr, "b0"))


def _bump_embedded(model: onnx.ModelProto) -> None:
    for p in model.metadata_props:
        if p.key == "pinstt_tube_float64":
            data = json.loads(p.value)
            data["state_dict"]["head.bias"]["values"][0] += 3.0
            p.value = json.dumps(data)


def _edit_embedded_and_hash(model: onnx.ModelProto) -> None:
    """A careful tamperer: moves the centre, rebuilds the graph and every hash consistently."""
    from pinstt.certify.certificate import weights_sha256
    from pinstt.certify.custody import embed_weights, net_from_embedded
    from pinstt.certify.export import _graph

    props = {p.key: p.value for p in model.metadata_props}
    net = net_from_embedded(props["pinstt_tube_float64"], "x")
    net.head_b[0] += 3.0  # the centre leaves the task's regions
    props.update(pinstt_tube_float64=embed_weights(net), weights_sha256=weights_sha256(net))
    fresh = _graph(net)
    onnx.helper.set_model_props(fresh, props)
    model.CopyFrom(fresh)


@pytest.mark.parametrize("edit, message", [
    (_set_prop("certified", "false"), "certified"),
    (_set_prop("spec_sha256", "0" * 64), "different spec"),
    (_bump_weight, "not the export of the certified weights"),
    (_bump_embedded, "weights_sha256"),
    (_edit_embedded_and_hash, "NOT certified"),
])
def test_simulate_refuses_tampered_onnx_and_labels_uncertified(pipeline, tmp_path, capsys, edit,
                                                               message) -> None:
    d = _copy(pipeline, tmp_path)
    bad = _tamper_onnx(d / "verified.onnx", d / "bad.onnx", edit)
    code, text, mcap = _simulate(d, bad, capsys)
    assert code == 4 and message in text and not mcap.exists()
    with pytest.raises(CertificateError):
        TubeModel(bad, case=d / f"{CASE}.yaml")
    code, text, mcap = _simulate(d, bad, capsys, "--uncertified")
    assert code == 0 and "UNCERTIFIED" in text
    summary = json.loads(mcap.with_suffix(".json").read_text())
    assert summary["meta"]["certification"] == "UNCERTIFIED"
    assert summary["summary"]["certification"] == "UNCERTIFIED"
    assert b"UNCERTIFIED" in mcap.read_bytes()  # in the MCAP's metadata record


def test_simulate_accepts_certified_and_refuses_changed_case(pipeline, tmp_path, capsys) -> None:
    d = _copy(pipeline, tmp_path)
    code, text, mcap = _simulate(d, d / "verified.onnx", capsys)
    assert code == 0 and "UNCERTIFIED" not in text
    assert json.loads(mcap.with_suffix(".json").read_text())["meta"]["certification"] == "certified"
    model = TubeModel(d / "verified.onnx", case=d / f"{CASE}.yaml")
    assert model.certified and model.float32_bound is not None
    yml = d / f"{CASE}.yaml"
    yml.write_text(yml.read_text().replace("L_c: 0.5", "L_c: 0.45"))
    code, text, _ = _simulate(d, d / "verified.onnx", capsys)
    assert code == 4 and "different case file" in text


def test_raw_onnx_needs_uncertified(pipeline, tmp_path) -> None:
    from pinstt.certify.export import export_onnx

    net, _ = load_tube(pipeline / "tube.npz")
    export_onnx(net, tmp_path / "raw.onnx", {}, np.linspace(0, net.t_final, 9), 1e-3)
    with pytest.raises(CertificateError, match="not a certified pinstt tube"):
        TubeModel(tmp_path / "raw.onnx", case=pipeline / f"{CASE}.yaml")
    assert not TubeModel(tmp_path / "raw.onnx", uncertified=True).certified


def test_a_case_named_in_the_model_is_never_opened(pipeline, tmp_path, monkeypatch) -> None:
    """Without case= the model is refused before anything its metadata names is read."""
    import pinstt.files.inputs

    opened: list[str] = []
    real = pinstt.files.inputs.read_input

    def spy(path, *args, **kwargs):
        opened.append(str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(pinstt.files.inputs, "read_input", spy)
    with pytest.raises(CertificateError, match="give the case settings"):
        TubeModel(pipeline / "verified.onnx")
    assert opened == []


def test_a_model_swapped_between_reads_is_refused_or_consistent(pipeline, tmp_path,
                                                                monkeypatch) -> None:
    """The file is read once: swapping it after that read changes nothing the model runs."""
    import onnx

    import pinstt.files.inputs

    target = tmp_path / "verified.onnx"
    shutil.copy(pipeline / "verified.onnx", target)
    forged = onnx.load(str(target))  # the certified model with its centre 5 m off
    for init in forged.graph.initializer:
        if init.name == "bc":  # the centre head's bias
            values = onnx.numpy_helper.to_array(init) + np.float32(5.0)
            init.CopyFrom(onnx.numpy_helper.from_array(values, init.name))
    real = pinstt.files.inputs.read_input

    def swap_after_read(path, *args, **kwargs):
        data = real(path, *args, **kwargs)
        if Path(path) == target:  # the attacker wins every race after the read
            onnx.save(forged, str(target))
        return data

    monkeypatch.setattr(pinstt.files.inputs, "read_input", swap_after_read)
    model = TubeModel(target, case=pipeline / f"{CASE}.yaml")
    reference = TubeModel(pipeline / "verified.onnx", case=pipeline / f"{CASE}.yaml")
    times = np.linspace(0.0, reference.t_final or 1.0, 7)
    assert model.certified
    np.testing.assert_array_equal(model.evaluate(times)[0], reference.evaluate(times)[0])
    swapped = TubeModel(target, uncertified=True)  # what a second read would have run
    assert np.max(np.abs(swapped.evaluate(times)[0] - reference.evaluate(times)[0])) > 1.0


# ---------------------------------------------------------------------------- the network itself


def test_one_dimensional_tube_for_two_dimensional_spec(pipeline, tmp_path, capsys) -> None:
    from pinstt.tube.network import TubeNet

    d = _copy(pipeline, tmp_path)
    _, meta = load_tube(d / "tube.npz")
    case = load_case(d / f"{CASE}.yaml")
    spec = parse_file(case.spec_path)
    narrow = TubeNet(1, spec.horizon, 16, 2, r_floor=0.05)
    with pytest.raises(ArtifactError, match="1-dimensional centre but the spec's signal has 2"):
        verify_tube(narrow, spec, case)
    save_tube(d / "narrow.npz", narrow, meta)
    code = main(["verify", "--case", str(d / f"{CASE}.yaml"), "--tube", str(d / "narrow.npz"),
                 "-o", str(d / "n.json")])
    assert code == 2 and not (d / "n.json").exists()
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_weights(pipeline, value) -> None:
    net, _ = load_tube(pipeline / "tube.npz")
    case = load_case(pipeline / f"{CASE}.yaml")
    spec = parse_file(case.spec_path)
    net.hidden[0][0][0, 0] = value
    with pytest.raises(ArtifactError, match="non-finite"):
        verify_tube(net, spec, case)
    # the checks behind it are NaN-safe too: neither the prover nor falsification passes
    assert not prove(net, "speed", 1e6, spec.horizon, max_cells=512).passed
    assert not prove(net, "radius_min", -1e6, spec.horizon, max_cells=512).passed
    net.head_b[0] = float("nan")
    fals = falsify(net, spec, grid_spacing=0.05, l_c=1e6, l_r=1e6, r_min=-1e6, signals=4)
    assert fals.violations


def test_depth_zero_tube_exports_within_bound(pipeline, tmp_path) -> None:
    from pinstt.certify.export import export_onnx
    from pinstt.tube.network import TubeNet

    torch.manual_seed(0)
    net = TubeNet(2, 15.0, 1, 0, r_floor=0.1, c_offset=[0.2, -0.3], c_scale=[0.5, 0.7])
    check = export_onnx(net, tmp_path / "affine.onnx", {}, np.linspace(0, 15, 301), 1e-4)
    assert 0 <= check.observed <= check.bound <= 1e-4
    c, r, dc, dr = TubeModel(tmp_path / "affine.onnx", uncertified=True).evaluate(np.array([0.0, 7.5]))
    assert c.shape == (2, 2) and dc.shape == (2, 2) and np.allclose(dc[0], dc[1], atol=1e-6)
