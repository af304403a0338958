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

Reading checks the file's CRCs (data section, summary and chunks): a file that is truncated,
corrupt or not MCAP raises ``ValueError`` naming the file.

``marblemaze.read_recording`` (compiled) reads a game recording into the game's own terms; this
module reads any channel, including the viewing ones (``/scene``, ``/tf``, ``/log``).
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

import numpy as np
import numpy.typing as npt
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader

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
#: Integers a float64 holds exactly (a column mixing floats with larger ones is objects).
_FLOAT_INT = 2**53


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
        if all(abs(v) <= _FLOAT_INT for v in given if type(v) is int):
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


#: What mcap, its decompressors and its record parsing raise for a file that is truncated, corrupt
#: or not MCAP (a CRC mismatch is a ValueError; a bad length, offset or id surfaces as any of these).
_BAD_FILE = (
    McapError,
    zstandard.ZstdError,
    ValueError,
    KeyError,
    IndexError,
    struct.error,
    EOFError,
    OverflowError,
    RuntimeError,
)
_MAGIC = b"\x89MCAP0\r\n"
#: A Footer record: opcode 0x02, length 20, summary_start, summary_offset_start, summary_crc.
_FOOTER = struct.Struct("<BQQQI")
#: A Data End record: opcode 0x0F, length 4, data_section_crc.
_DATA_END = struct.Struct("<BQI")
#: Magic, data end, footer and magic: the least an MCAP file holds.
_MIN_SIZE = 2 * len(_MAGIC) + _DATA_END.size + _FOOTER.size


def _crc32(f: Any, start: int, end: int) -> int:
    """The CRC-32 of the bytes [start, end) of `f`, read in blocks."""
    f.seek(start)
    crc, left = 0, end - start
    while left > 0:
        block = f.read(min(left, 1 << 20))
        if not block:
            raise EOFError(f"the file ends at {end - left} bytes, before {end}")
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc


def _check_crcs(f: Any, size: int) -> None:
    """Check the file's own CRCs of its data and summary sections (zero: not written).

    mcap's seeking reader checks only the chunks it decompresses; a flipped byte in a message
    index, the summary (channels, chunk offsets) or an uncompressed record would pass unseen.
    """
    footer_at = size - len(_MAGIC) - _FOOTER.size
    f.seek(footer_at)
    tail = f.read(_FOOTER.size + len(_MAGIC))
    opcode, length, summary_start, _offsets, summary_crc = _FOOTER.unpack(tail[: _FOOTER.size])
    if tail[_FOOTER.size :] != _MAGIC or opcode != 0x02 or length != _FOOTER.size - 9:
        raise McapError("no MCAP footer at the end of the file")
    if not len(_MAGIC) + _DATA_END.size <= (summary_start or footer_at) <= footer_at:
        raise McapError(f"the footer's summary start {summary_start} is outside the file")
    data_end_at = (summary_start or footer_at) - _DATA_END.size
    f.seek(data_end_at)
    opcode, length, data_crc = _DATA_END.unpack(f.read(_DATA_END.size))
    if opcode != 0x0F or length != _DATA_END.size - 9:
        raise McapError("no Data End record before the summary")
    if data_crc != 0 and _crc32(f, 0, data_end_at) != data_crc:
        raise McapError("the data section's CRC does not match")
    # The summary's CRC runs up to the footer's own CRC field.
    if summary_start != 0 and summary_crc != 0:
        if _crc32(f, summary_start, footer_at + _FOOTER.size - 4) != summary_crc:
            raise McapError("the summary section's CRC does not match")


@contextmanager
def _as_bad_file(path: str | os.PathLike[str]) -> Iterator[None]:
    """mcap's failures while reading `path` as one ``ValueError`` naming the file."""
    try:
        yield
    except _BAD_FILE as e:
        raise ValueError(f"{os.fspath(path)}: truncated or corrupt MCAP file ({type(e).__name__}: {e})") from e


def read_channels(path: str | os.PathLike[str], topics: Iterable[str] | None = None) -> dict[str, npt.NDArray[np.void]]:
    """Every channel (or those in `topics`) of the MCAP file at `path`, as structured arrays by topic.

    Raises ``ValueError`` naming the file for a file that is truncated, corrupt (the CRC of its
    data section, its summary or a chunk does not match) or not MCAP, and naming the topic for a channel that is not JSON-encoded
    or a message that does not decode; ``OSError`` when the file cannot be read.
    """
    wanted = None if topics is None else set(topics)
    rows: dict[str, list[dict[str, Any]]] = {}
    times: dict[str, list[tuple[float, float]]] = {}
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < _MIN_SIZE:
            raise ValueError(f"{os.fspath(path)}: truncated or corrupt MCAP file ({size} bytes)")
        with _as_bad_file(path):
            _check_crcs(f, size)
            f.seek(0)
            # No record is longer than the file: a corrupt length must not allocate gigabytes.
            reader = SeekingReader(f, validate_crcs=True, record_size_limit=size)
            summary = reader.get_summary()
            messages = reader.iter_messages(topics=None if wanted is None else list(wanted))
        if summary is not None:
            for ch in summary.channels.values():
                if wanted is None or ch.topic in wanted:
                    rows.setdefault(ch.topic, [])
                    times.setdefault(ch.topic, [])
        while True:
            # Only mcap's own reading is translated: the decoding below names its faults itself.
            with _as_bad_file(path):
                item = next(messages, None)
            if item is None:
                break
            _schema, channel, message = item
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
