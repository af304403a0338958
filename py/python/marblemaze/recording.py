"""MCAP recordings as numpy structured arrays, one per channel.

``read_channels`` reads any MCAP file whose channels use the ``json`` message encoding (the
recordings the ``marblemaze`` binary and ``play_teacher(record=...)`` write, which Foxglove also
opens) with the official ``mcap`` reader. Each message is flattened (nested objects become dotted
field names, e.g. ``truth.position.x``) and the channel becomes one structured array with the
fields ``log_time`` and ``publish_time`` (seconds, float64) followed by the message's fields:
float64 for numbers, bool for booleans, int64 for integers (uint64 for a field with integers
beyond int64, such as 64-bit seeds), and object for strings, lists and integers no one of those
holds exactly. A field a message lacks is NaN (numbers), False (booleans), -1 (int64) or None
(objects; a uint64 field with a message that lacks it is object).

``marblemaze.read_recording`` (compiled) reads a game recording into the game's own terms; this
module reads any channel, including the viewing ones (``/scene``, ``/tf``, ``/log``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from mcap.reader import make_reader

__all__ = ["flatten", "read_channels", "to_structured"]


def flatten(message: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one flat dict with dotted keys (lists stay values)."""
    out: dict[str, Any] = {}
    for key, value in message.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


_INT64 = (-(2**63), 2**63 - 1)
_UINT64 = (0, 2**64 - 1)
#: Integers a float64 holds without overflow (beyond, float() raises OverflowError).
_FLOAT_INT = 2**1024


def _kind(values: Iterable[Any]) -> str:
    present = list(values)
    given = [v for v in present if v is not None]
    kinds = {type(v) for v in given}
    if not kinds:
        return "object"
    if kinds <= {bool}:
        return "bool"
    if kinds <= {int}:
        lo, hi = min(given), max(given)
        if _INT64[0] <= lo and hi <= _INT64[1]:
            return "int"
        # uint64 has no value left for "missing": a column that lacks one is objects.
        if _UINT64[0] <= lo and hi <= _UINT64[1] and len(given) == len(present):
            return "uint"
        return "object"
    if kinds <= {int, float}:
        if all(abs(v) < _FLOAT_INT for v in given if type(v) is int):
            return "float"
    return "object"


_DTYPES = {"bool": np.bool_, "int": np.int64, "uint": np.uint64, "float": np.float64, "object": object}
_MISSING = {"bool": False, "int": -1, "uint": 0, "float": np.nan, "object": None}


def to_structured(rows: list[dict[str, Any]], times: list[tuple[float, float]]) -> npt.NDArray[np.void]:
    """Flat message dicts (with their (log_time, publish_time) in seconds) as one structured array."""
    names: list[str] = []
    seen: set[str] = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                names.append(k)
    kinds = {n: _kind([r.get(n) for r in rows]) for n in names}
    dtype = np.dtype(
        [("log_time", np.float64), ("publish_time", np.float64)] + [(n, _DTYPES[kinds[n]]) for n in names]
    )
    out = np.empty(len(rows), dtype=dtype)
    if rows:
        out["log_time"] = [t[0] for t in times]
        out["publish_time"] = [t[1] for t in times]
    for n in names:
        missing = _MISSING[kinds[n]]
        column = [r.get(n, missing) for r in rows]
        if kinds[n] == "object":
            col = np.empty(len(rows), dtype=object)
            col[:] = column
            out[n] = col
        else:
            out[n] = [missing if v is None else v for v in column]
    return out


def read_channels(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> dict[str, npt.NDArray[np.void]]:
    """Every channel (or those in `topics`) of the MCAP file at `path`, as structured arrays by topic.

    Raises ``ValueError`` naming the topic for a channel that is not JSON-encoded or a message
    that does not decode.
    """
    wanted = None if topics is None else set(topics)
    rows: dict[str, list[dict[str, Any]]] = {}
    times: dict[str, list[tuple[float, float]]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is not None:
            for ch in summary.channels.values():
                if wanted is None or ch.topic in wanted:
                    rows.setdefault(ch.topic, [])
                    times.setdefault(ch.topic, [])
        for _schema, channel, message in reader.iter_messages(topics=None if wanted is None else list(wanted)):
            topic = channel.topic
            if channel.message_encoding != "json":
                raise ValueError(f"{os.fspath(path)}: channel `{topic}` is {channel.message_encoding!r}, not json")
            try:
                decoded = json.loads(message.data)
            except (UnicodeDecodeError, json.JSONDecodeError) as e:
                raise ValueError(f"{os.fspath(path)}: a message on `{topic}` does not decode: {e}") from e
            if not isinstance(decoded, dict):
                decoded = {"value": decoded}
            rows.setdefault(topic, []).append(flatten(decoded))
            times.setdefault(topic, []).append((message.log_time * 1e-9, message.publish_time * 1e-9))
    return {t: to_structured(rows[t], times[t]) for t in rows}
