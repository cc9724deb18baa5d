"""The kernel measurement (pinstt.certify.kernels): every float32 of the needed binades, its cache
(keyed, digest-checked), and a kernel less accurate than the model widens the bound."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pinstt.certify import float32, kernels
from pinstt.certify.params import NetParams


def test_binades_cover_every_float_of_the_range() -> None:
    assert kernels.binade_ids(1.0, 2.0) == [127, 128]
    ids = kernels.binade_ids(-1e-3, 2e-3)
    assert 0 in ids and 256 in ids  # both signs of zero and the subnormals
    for x in np.float32([-1e-3, -1e-30, 0.0, 1e-40, 1.5e-3, 2e-3]):
        b = int(np.array(x).view(np.uint32)) >> 23
        assert b in ids, x
    assert 1e-2 not in [float(np.float32(2.0 ** ((b & 255) - 127))) for b in ids]
    with pytest.raises(ValueError):
        kernels.binade_ids(0.0, float("inf"))


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):  # noqa: ANN001, ANN201
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("PINSTT_KERNEL_CACHE", raising=False)
    return tmp_path


def test_measurement_is_cached_keyed_and_digest_checked(cache_dir, monkeypatch) -> None:
    first = kernels.measure({"log": (1.0, 1.9)})["log"]
    assert first.binades == 1 and 0 < first.max_ratio <= 1.0  # onnxruntime's Log is accurate
    path = kernels.cache_file(kernels.installation_key())
    assert path.is_relative_to(cache_dir) and path.exists()
    calls = []
    real = kernels._measure_binade
    monkeypatch.setattr(kernels, "_measure_binade",
                        lambda *a: calls.append(a[-1]) or real(*a))
    assert kernels.measure({"log": (1.0, 1.9)})["log"].max_ratio == first.max_ratio
    assert calls == []  # read from the cache
    data = json.loads(path.read_text())
    data["results"]["log"]["127"][0] = 0.0  # an edited result: the digest no longer matches
    path.write_text(json.dumps(data))
    assert kernels.measure({"log": (1.0, 1.9)})["log"].max_ratio == first.max_ratio
    assert calls == [127]
    data = json.loads(path.read_text())
    data["key"]["onnxruntime"] = "0.0"  # another installation's file is never read
    path.write_text(json.dumps(data))
    kernels.measure({"log": (1.0, 1.9)})
    assert calls == [127, 127]


def _head_only() -> NetParams:
    """A depth-0 tube whose radius logit stays in [2, 3]: Sigmoid, Exp, Log, no Tanh."""
    return NetParams(dim=1, t_final=1.0, activation="tanh", hidden=(),
                     head_w=np.array([[0.2], [0.5]]), head_b=np.array([0.1, 2.5]),
                     c_offset=np.zeros(1), c_scale=np.ones(1), r_floor=0.1, r_scale=1.0)


def test_a_kernel_less_accurate_than_the_model_widens_the_bound(cache_dir, monkeypatch) -> None:
    net = _head_only()
    bound, record = kernels.measured_bound(net, 64)
    assert record["holds"] and record["label"] == "measured"
    assert set(record["kernels"]) == {"sigmoid", "exp", "log"}
    assert all(k["status"] == "within the model" for k in record["kernels"].values())
    # a model 100 times tighter than onnxruntime's Log: measured, found short, widened
    monkeypatch.setitem(float32.FUNC_ACCURACY, "log", (0.0, float32.U / 100))
    tight, tight_record = kernels.measured_bound(net, 64)
    log = tight_record["kernels"]["log"]
    assert log["status"] == "widened to the measured accuracy" and tight_record["holds"]
    assert log["accuracy_used"]["rel"] >= log["max_error_over_modelled"] * float32.U / 100
    assert np.isfinite(tight.worst) and tight.worst > 0
    # a kernel no finite model holds for gives an infinite bound (the float32 check fails)
    monkeypatch.setattr(kernels, "_measure_binade", lambda *a: [float("inf"), float("inf")])
    monkeypatch.setenv("PINSTT_KERNEL_CACHE", "off")
    broken, broken_record = kernels.measured_bound(net, 64)
    assert not broken_record["holds"] and broken.worst == float("inf")
