"""One MCAP logger for every pinstt stage (training, verification, simulation).

Messages are JSON-encoded with a JSON Schema per topic (given, or inferred from the first
message), chunks zstd-compressed; the file opens in Foxglove. Scene helpers emit
``foxglove.SceneUpdate`` messages (spheres for the tube, cubes/cylinders/spheres for regions,
line strips for trajectories).

Atomic and robust: the log is written to a temporary file beside the target. A normal close
renames it onto the target; an exception or KeyboardInterrupt inside the ``with`` block still
finishes the MCAP (a valid, indexed file) and keeps it as ``<stem>.interrupted.mcap``, never at
the target path. Written as one output of a stage (:class:`pinstt.files.outputs.OutputSet`), the
log lands with the stage's other outputs, and an interrupted one is removed with them.

Example::

    with McapLog("artifacts/quadrotor/sim/nominal.mcap", metadata=meta) as log:
        log.write("/state", t, {"x": x.tolist()})
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from pinstt import __version__
from pinstt.files.outputs import WRITE_ERRNOS, land, output_error, stage_temp, unstage, write_step

#: Name of the MCAP metadata record holding the caller's metadata dict (as JSON).
METADATA_NAME = "pinstt"
SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"


# ----------------------------------------------------------------------------------------
# JSON encoding and schemas


def _plain(obj: Any) -> Any:
    """``obj`` with numpy values turned into JSON types and non-finite floats into None."""
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def _numpy_default(obj: Any) -> Any:
    """json.dumps hook for numpy arrays and scalars (the fast path)."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"cannot log a {type(obj).__name__} as JSON")


def encode_json(message: Any) -> bytes:
    """Strict JSON bytes of ``message`` (NaN/inf become null, numpy becomes lists/numbers)."""
    try:
        text = json.dumps(message, default=_numpy_default, allow_nan=False, separators=(",", ":"))
    except ValueError:  # a non-finite float somewhere: sanitise (slow path, rare)
        text = json.dumps(_plain(message), allow_nan=False, separators=(",", ":"))
    return text.encode()


def infer_schema(value: Any) -> dict[str, Any]:
    """A simple JSON Schema describing ``value`` (objects, arrays by first item, scalars)."""
    if isinstance(value, Mapping):
        return {"type": "object", "properties": {str(k): infer_schema(v) for k, v in value.items()}}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return {"type": "array", "items": infer_schema(value[0]) if value else {}}
    if isinstance(value, (bool, np.bool_)):
        return {"type": "boolean"}
    if isinstance(value, (int, np.integer)):
        return {"type": "integer"}
    if isinstance(value, (float, np.floating)):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if value is None:
        return {"type": "null"}
    return {}


def _time_ns(t_seconds: float) -> int:
    """Log time in integer nanoseconds (MCAP's clock); t must be finite and >= 0."""
    if not math.isfinite(t_seconds) or t_seconds < 0:
        raise ValueError(f"log time must be a finite number of seconds >= 0, got {t_seconds!r}")
    return int(round(t_seconds * 1e9))


def interrupted_path(target: str | os.PathLike[str]) -> Path:
    """Where an interrupted log of ``target`` is kept: ``<stem>.interrupted.mcap`` beside it."""
    target = Path(target)
    return target.with_name(f"{target.stem}.interrupted.mcap")


# ----------------------------------------------------------------------------------------
# foxglove.SceneUpdate (JSON encoding)


def _obj(props: Mapping[str, Any]) -> dict[str, Any]:
    """JSON Schema of an object with these properties."""
    return {"type": "object", "properties": dict(props)}


_NUM = {"type": "number"}
_VEC3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM})
_QUAT = _obj({"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
_POSE = _obj({"position": _VEC3, "orientation": _QUAT})
_COLOR = _obj({"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM})
_TIME = _obj({"sec": {"type": "integer", "minimum": 0},
              "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
_SOLID = _obj({"pose": _POSE, "size": _VEC3, "color": _COLOR})
_CYLINDER = _obj({"pose": _POSE, "size": _VEC3, "bottom_scale": _NUM, "top_scale": _NUM,
                  "color": _COLOR})
_LINE = _obj({"type": {"type": "integer", "enum": [0, 1, 2],
                       "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
              "pose": _POSE, "thickness": _NUM, "scale_invariant": {"type": "boolean"},
              "points": {"type": "array", "items": _VEC3},
              "color": _COLOR, "colors": {"type": "array", "items": _COLOR},
              "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}})
_TEXT = _obj({"pose": _POSE, "billboard": {"type": "boolean"}, "font_size": _NUM,
              "scale_invariant": {"type": "boolean"}, "color": _COLOR, "text": {"type": "string"}})
_ENTITY = _obj({
    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
    "lifetime": _TIME, "frame_locked": {"type": "boolean"},
    "metadata": {"type": "array", "items": _obj({"key": {"type": "string"},
                                                 "value": {"type": "string"}})},
    "arrows": {"type": "array", "items": {"type": "object"}},
    "cubes": {"type": "array", "items": _SOLID},
    "spheres": {"type": "array", "items": _SOLID},
    "cylinders": {"type": "array", "items": _CYLINDER},
    "lines": {"type": "array", "items": _LINE},
    "triangles": {"type": "array", "items": {"type": "object"}},
    "texts": {"type": "array", "items": _TEXT},
    "models": {"type": "array", "items": {"type": "object"}},
})
#: JSON Schema of foxglove.SceneUpdate (the fields pinstt writes, laid out as Foxglove's).
SCENE_UPDATE_SCHEMA: dict[str, Any] = {
    "title": SCENE_SCHEMA_NAME,
    "description": "An update to the entities displayed in a 3D scene",
    **_obj({"deletions": {"type": "array", "items": _obj({
        "timestamp": _TIME, "type": {"type": "integer", "enum": [0, 1],
                                     "description": "0 MATCHING_ID, 1 ALL"},
        "id": {"type": "string"}})},
        "entities": {"type": "array", "items": _ENTITY}}),
}

Color = Sequence[float]


def _time(t_seconds: float) -> dict[str, int]:
    """Foxglove time {sec, nsec}."""
    ns = _time_ns(t_seconds)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _point(p: Sequence[float]) -> dict[str, float]:
    """{x, y, z} from 1 to 3 coordinates (missing ones 0, so 2-D signals lie in z = 0)."""
    q = [float(v) for v in p][:3] + [0.0] * (3 - min(3, len(p)))
    return {"x": q[0], "y": q[1], "z": q[2]}


def _pose(p: Sequence[float]) -> dict[str, Any]:
    """Pose at p with the identity orientation."""
    return {"position": _point(p), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _color(rgba: Color) -> dict[str, float]:
    """{r, g, b, a} in [0, 1]."""
    r, g, b, a = (list(rgba) + [1.0])[:4]
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def scene_sphere(centre: Sequence[float], diameter: float | Sequence[float],
                 color: Color) -> dict[str, Any]:
    """A SpherePrimitive at ``centre`` (2 or 3 coordinates) of ``diameter`` (per axis or one)."""
    size = [float(diameter)] * 3 if np.ndim(diameter) == 0 else [float(v) for v in diameter]
    return {"pose": _pose(centre), "size": _point(size), "color": _color(color)}


def scene_cube(centre: Sequence[float], size: Sequence[float], color: Color) -> dict[str, Any]:
    """A CubePrimitive at ``centre`` with edge lengths ``size`` (x, y, z)."""
    return {"pose": _pose(centre), "size": _point(size), "color": _color(color)}


def scene_cylinder(centre: Sequence[float], diameter: float, height: float,
                   color: Color) -> dict[str, Any]:
    """A CylinderPrimitive along z (Foxglove's cylinder axis) at ``centre``."""
    return {"pose": _pose(centre), "size": _point([diameter, diameter, height]),
            "bottom_scale": 1.0, "top_scale": 1.0, "color": _color(color)}


def scene_line_strip(points: Iterable[Sequence[float]], color: Color,
                     thickness: float = 0.03) -> dict[str, Any]:
    """A LinePrimitive (LINE_STRIP) through ``points`` (N, 2 or 3)."""
    return {"type": 0, "pose": _pose([0.0, 0.0, 0.0]), "thickness": float(thickness),
            "scale_invariant": False, "points": [_point(p) for p in points],
            "color": _color(color), "colors": [], "indices": []}


def scene_entity(entity_id: str, t_seconds: float, *, frame_id: str = "world",
                 spheres: Sequence[dict[str, Any]] = (), cubes: Sequence[dict[str, Any]] = (),
                 cylinders: Sequence[dict[str, Any]] = (), lines: Sequence[dict[str, Any]] = (),
                 texts: Sequence[dict[str, Any]] = (),
                 metadata: Mapping[str, str] | None = None) -> dict[str, Any]:
    """A SceneEntity (lifetime 0: shown until replaced by the same id) of the given primitives."""
    return {"timestamp": _time(t_seconds), "frame_id": frame_id, "id": entity_id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False,
            "metadata": [{"key": str(k), "value": str(v)} for k, v in (metadata or {}).items()],
            "arrows": [], "cubes": list(cubes), "spheres": list(spheres),
            "cylinders": list(cylinders), "lines": list(lines), "triangles": [],
            "texts": list(texts), "models": []}


# ----------------------------------------------------------------------------------------
# The writer


class McapLog:
    """Context manager writing one MCAP log atomically (see the module docstring).

    Parameters
    ----------
    path: the target ``.mcap``; created only when the log closes normally.
    metadata: JSON-able dict stored in the MCAP metadata record ``pinstt`` (e.g. ``make_meta``).
    chunk_size: bytes per zstd-compressed chunk.
    """

    def __init__(self, path: str | os.PathLike[str], *, metadata: Mapping[str, Any],
                 chunk_size: int = 1 << 20) -> None:
        """Remember the target; nothing is written before ``__enter__``/``open``."""
        self.path = Path(path)
        self.metadata = dict(metadata)
        self.chunk_size = chunk_size
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channels: dict[str, tuple[int, dict[str, Any]]] = {}
        self._schemas: dict[str, int] = {}
        self._sequence = 0

    def open(self) -> McapLog:
        """Create the temporary file beside the target and write the header and metadata."""
        if self._writer is not None:
            raise RuntimeError(f"{self.path}: log already open")
        self._tmp, self._staged = stage_temp(self.path)
        try:
            self._stream = open(self._tmp, "wb")  # noqa: SIM115 - closed by close()
        except BaseException:
            unstage(self._tmp, self.path, self._staged)
            raise
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"pinstt {__version__}")
        self._writer.add_metadata(METADATA_NAME, {"json": encode_json(self.metadata).decode()})
        return self

    def __enter__(self) -> McapLog:
        """Open the log."""
        return self.open()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        """Finish the MCAP; rename onto the target, or keep it as ``.interrupted.mcap``."""
        self.close(interrupted=exc_type is not None)

    def close(self, interrupted: bool = False) -> Path:
        """Finish the file (always a valid MCAP) and move it into place; return where it went."""
        if self._writer is None or self._stream is None:
            raise RuntimeError(f"{self.path}: log is not open")
        if interrupted and self._staged:  # the stage's outputs are all dropped with it
            with contextlib.suppress(OSError):  # a full disk fails the last flush too
                self._stream.close()
            self._writer = self._stream = None
            unstage(self._tmp, self.path, self._staged)
            return self.path
        try:
            self._writer.finish()
            self._stream.close()
        except BaseException as exc:  # cannot even finish: leave no temporary file behind
            with contextlib.suppress(OSError):
                self._stream.close()
            unstage(self._tmp, self.path, self._staged)
            if isinstance(exc, OSError) and exc.errno in WRITE_ERRNOS:
                raise output_error(self.path, exc) from None
            raise
        finally:
            self._writer = self._stream = None
        try:
            write_step("written", self.path)
        except BaseException:
            unstage(self._tmp, self.path, self._staged)
            raise
        if self._staged:  # part of a stage's outputs: they land together, at its commit
            return self.path
        final = interrupted_path(self.path) if interrupted else self.path
        land(self._tmp, final)
        return final

    def _open_writer(self) -> Writer:
        """The MCAP writer; RuntimeError if the log is not open."""
        if self._writer is None:
            raise RuntimeError(f"{self.path}: log is not open (use it in a with block)")
        return self._writer

    def _channel(self, topic: str, schema: Mapping[str, Any] | None, message: Any,
                 schema_name: str | None) -> int:
        """Channel id of ``topic``, registering it (and its schema) on first use."""
        if topic in self._channels:
            channel_id, known = self._channels[topic]
            if schema is not None and dict(schema) != known:
                raise ValueError(f"topic {topic!r} already has a different schema")
            return channel_id
        writer = self._open_writer()
        schema = dict(schema) if schema is not None else infer_schema(message)
        name = schema_name or str(schema.get("title") or topic.strip("/").replace("/", ".")
                                  or "message")
        key = json.dumps([name, schema], sort_keys=True)
        if key not in self._schemas:
            self._schemas[key] = writer.register_schema(
                name=name, encoding="jsonschema", data=json.dumps(schema).encode())
        channel_id = writer.register_channel(topic=topic, message_encoding="json",
                                                   schema_id=self._schemas[key])
        self._channels[topic] = (channel_id, schema)
        return channel_id

    def write(self, topic: str, t_seconds: float, message: Mapping[str, Any],
              schema: Mapping[str, Any] | None = None, *, schema_name: str | None = None) -> None:
        """Log ``message`` (a JSON-able dict; numpy allowed) on ``topic`` at time t (s)."""
        channel_id = self._channel(topic, schema, message, schema_name)
        ns = _time_ns(float(t_seconds))
        try:
            self._open_writer().add_message(channel_id, log_time=ns, data=encode_json(message),
                                            publish_time=ns, sequence=self._sequence)
        except OSError as exc:  # a full disk as a chunk is flushed: name this log
            if exc.errno in WRITE_ERRNOS:
                raise output_error(self.path, exc) from None
            raise
        self._sequence += 1

    def write_scene_update(self, topic: str, t_seconds: float,
                           entities: Sequence[Mapping[str, Any]],
                           deletions: Sequence[Mapping[str, Any]] = ()) -> None:
        """Log a ``foxglove.SceneUpdate`` of ``entities`` (built with :func:`scene_entity`)."""
        self.write(topic, t_seconds, {"deletions": list(deletions), "entities": list(entities)},
                   SCENE_UPDATE_SCHEMA, schema_name=SCENE_SCHEMA_NAME)


# ----------------------------------------------------------------------------------------
# Reading


def _log_bytes(path: str | os.PathLike[str], data: bytes | None) -> io.BytesIO:
    """The log ``path`` as a stream: ``data`` when given, else one capped read of the file."""
    from pinstt.files.inputs import LOG_LIMIT, read_input

    return io.BytesIO(read_input(path, "MCAP log", limit=LOG_LIMIT) if data is None else data)


def read_topics(path: str | os.PathLike[str],
                topics: Iterable[str] | None = None, *,
                data: bytes | None = None) -> dict[str, list[tuple[float, Any]]]:
    """Every message of a pinstt MCAP by topic: ``{topic: [(t_seconds, decoded JSON), ...]}``,
    in log-time order (``data``: the file's bytes, if already read)."""
    out: dict[str, list[tuple[float, Any]]] = {}
    reader = make_reader(_log_bytes(path, data))
    for _schema, channel, message in reader.iter_messages(
            topics=list(topics) if topics is not None else None, log_time_order=True):
        out.setdefault(channel.topic, []).append(
            (message.log_time * 1e-9, json.loads(message.data)))
    return out


def read_metadata(path: str | os.PathLike[str], *, data: bytes | None = None) -> dict[str, Any]:
    """The metadata dict a :class:`McapLog` stored (empty if the file has none)."""
    for record in make_reader(_log_bytes(path, data)).iter_metadata():
        if record.name == METADATA_NAME:
            return json.loads(record.metadata["json"])
    return {}


def read_schemas(path: str | os.PathLike[str], *,
                 data: bytes | None = None) -> dict[str, tuple[str, dict[str, Any]]]:
    """``{topic: (schema name, JSON Schema)}`` of every channel in the file."""
    summary = make_reader(_log_bytes(path, data)).get_summary()
    if summary is None:
        return {}
    out = {}
    for channel in summary.channels.values():
        schema = summary.schemas.get(channel.schema_id)
        if schema is not None:
            out[channel.topic] = (schema.name, json.loads(schema.data))
    return out
