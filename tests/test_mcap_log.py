"""MCAP logger: round trip, schemas, scene updates, atomic and interrupted writes, sim logs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from _tubes import QUAD_CONTROLLER, QUAD_SYSTEM, quadrotor_tube
from mcap.reader import make_reader

from pinstt.sim.closed_loop import write_simulation_log
from pinstt.sim.mcap_log import (SCENE_SCHEMA_NAME, McapLog, encode_json, infer_schema,
                                 interrupted_path, read_metadata, read_schemas, read_topics,
                                 scene_entity, scene_line_strip, scene_sphere)
from pinstt.sim.scenario import run_scenario


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_round_trip_with_metadata_and_schemas(tmp_path: Path) -> None:
    target = tmp_path / "logs" / "run.mcap"
    given = {"type": "object", "properties": {"loss": {"type": "number"}}}
    with McapLog(target, metadata={"kind": "log", "seed": 3}) as log:
        for k in range(4):
            log.write("/state", 0.5 * k, {"x": np.arange(3.0) * k, "k": k, "ok": True})
            log.write("/train/loss", 0.5 * k, {"loss": 1.0 / (k + 1)}, schema=given)
        assert not target.exists()  # nothing at the target before a clean close
    assert target.is_file() and _leftovers(target.parent) == []
    topics = read_topics(target)
    assert [t for t, _ in topics["/state"]] == [0.0, 0.5, 1.0, 1.5]
    assert topics["/state"][2][1] == {"x": [0.0, 2.0, 4.0], "k": 2, "ok": True}
    assert topics["/train/loss"][3][1]["loss"] == pytest.approx(0.25)
    assert read_metadata(target) == {"kind": "log", "seed": 3}
    schemas = read_schemas(target)
    assert schemas["/train/loss"][1] == given
    assert schemas["/state"][1]["properties"]["x"] == {"type": "array",
                                                       "items": {"type": "number"}}
    with open(target, "rb") as stream:  # zstd chunks, JSON messages
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert {ch.message_encoding for ch in summary.channels.values()} == {"json"}
        assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_schema_conflict_and_bad_times_are_refused(tmp_path: Path) -> None:
    with McapLog(tmp_path / "a.mcap", metadata={}) as log:
        log.write("/x", 0.0, {"a": 1}, schema={"type": "object"})
        with pytest.raises(ValueError, match="different schema"):
            log.write("/x", 1.0, {"a": 1}, schema={"type": "array"})
        with pytest.raises(ValueError, match="log time"):
            log.write("/x", -1.0, {"a": 1})


def test_non_finite_values_become_null() -> None:
    assert json.loads(encode_json({"a": float("nan"), "b": np.array([1.0, np.inf])})) == \
        {"a": None, "b": [1.0, None]}
    assert infer_schema({"a": [1, 2], "b": "s", "c": None})["properties"] == {
        "a": {"type": "array", "items": {"type": "integer"}}, "b": {"type": "string"},
        "c": {"type": "null"}}


def test_scene_update_uses_foxglove_schema(tmp_path: Path) -> None:
    path = tmp_path / "scene.mcap"
    with McapLog(path, metadata={}) as log:
        log.write_scene_update("/scene", 1.25, [scene_entity(
            "tube", 1.25, spheres=[scene_sphere([1.0, 2.0], 1.0, (0, 0, 1, 0.3))],
            lines=[scene_line_strip([[0, 0, 0], [1, 1, 1]], (1, 0, 0))])])
    name, schema = read_schemas(path)["/scene"]
    assert name == SCENE_SCHEMA_NAME == "foxglove.SceneUpdate"
    assert set(schema["properties"]) == {"deletions", "entities"}
    (t, msg), = read_topics(path)["/scene"]
    ent = msg["entities"][0]
    assert t == 1.25 and ent["timestamp"] == {"sec": 1, "nsec": 250000000}
    assert ent["spheres"][0]["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 0.0}
    assert ent["spheres"][0]["size"] == {"x": 1.0, "y": 1.0, "z": 1.0}
    assert ent["lines"][0]["type"] == 0 and len(ent["lines"][0]["points"]) == 2


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_interrupted_log_is_valid_and_kept_aside(tmp_path: Path, error: type) -> None:
    target = tmp_path / "train.mcap"
    target.write_bytes(b"previous good log")
    with pytest.raises(error):
        with McapLog(target, metadata={"stage": "train"}) as log:
            for k in range(3):
                log.write("/loss", float(k), {"loss": float(k)})
            raise error()
    assert target.read_bytes() == b"previous good log"  # the target is never replaced
    kept = interrupted_path(target)
    assert kept == tmp_path / "train.interrupted.mcap" and kept.is_file()
    assert [m["loss"] for _, m in read_topics(kept)["/loss"]] == [0.0, 1.0, 2.0]
    assert read_metadata(kept) == {"stage": "train"}
    assert _leftovers(tmp_path) == []


def test_simulation_log_has_every_topic_and_summary(tmp_path: Path) -> None:
    res = run_scenario(quadrotor_tube(), QUAD_SYSTEM, QUAD_CONTROLLER,
                       {"disturbance": "random", "bound": 0.3, "seed": 1}, t_final=2.0,
                       rollouts=3, regions_for_scene={
                           "S": {"shape": "ball", "center": [1, 1, 1], "radius": 0.5},
                           "O": {"shape": "cylinder", "axis": 2, "center": [2, 2.5],
                                 "radius": 0.5}})
    spec = tmp_path / "quadrotor.stl"
    spec.write_text("spec true\n")
    mcap_path, json_path = write_simulation_log(res, tmp_path / "sim" / "random.mcap",
                                                inputs={"spec": spec}, seed=1)
    topics = read_topics(mcap_path)
    assert set(topics) == {"/state", "/control", "/funnel", "/tube", "/margin", "/scene"}
    for name in ("/state", "/control", "/funnel", "/tube", "/margin"):
        assert len(topics[name]) == 201
    state = topics["/state"][100][1]
    np.testing.assert_allclose(state["x"], res.x[100])
    assert np.asarray(topics["/control"][0][1]["u"]).shape == (3, 3)
    assert read_schemas(mcap_path)["/scene"][0] == "foxglove.SceneUpdate"
    ids = {e["id"] for _, m in topics["/scene"] for e in m["entities"]}
    assert {"region/S/0", "region/O/1", "tube/0"} <= ids
    meta = read_metadata(mcap_path)
    assert meta["kind"] == "log" and meta["signal_dim"] == 3 and meta["rollouts"] == 3
    assert meta["inputs"]["spec"]["sha256"] and len(meta["regions"]) == 2
    summary = json.loads(json_path.read_text())
    assert json_path.name == "random.json"
    assert summary["meta"]["kind"] == "simulation" and summary["meta"]["seed"] == 1
    assert summary["summary"]["tube"]["exits"] == 0
