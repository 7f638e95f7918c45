"""Read a damaged or truncated MCAP file as far as it goes, and say what was skipped.

The reference reader stops at the first bad byte (a segment cut short by kill -9 has no
footer, a flipped bit fails a chunk's CRC). This reader walks the records itself: a
truncated record ends the walk, a chunk that fails to decompress or fails its CRC is
skipped and the walk goes on, and garbage between records is skipped by searching for the
next chunk that checks out. Messages are decoded from JSON; a message that does not decode
is skipped too. Every skip is reported with its byte offset and reason.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_METADATA, OP_DATA_END, OP_MAX = 0x0C, 0x0F, 0x10
_OPNAMES = {
    1: "header",
    2: "footer",
    3: "schema",
    4: "channel",
    5: "message",
    6: "chunk",
    7: "message index",
    8: "chunk index",
    9: "attachment",
    10: "attachment index",
    11: "statistics",
    12: "metadata",
    13: "metadata index",
    14: "summary offset",
    15: "data end",
}
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_CHUNK = struct.Struct("<QQQII")


@dataclass
class Message:
    topic: str
    log_time: int
    data: Any
    """The decoded JSON object."""


_INDEX_OPS = frozenset({2, 7, 8, 10, 11, 13, 14, 15})


@dataclass
class Skip:
    offset: int
    length: int
    reason: str
    data_lost: bool = True
    """False when only an index or summary record was lost (the messages are all there)."""

    def __str__(self) -> str:
        return f"byte {self.offset} (+{self.length}): {self.reason}"


@dataclass
class Salvage:
    path: Path
    messages: list[Message] = field(default_factory=list)
    skipped: list[Skip] = field(default_factory=list)
    complete: bool = False
    """The file ends with a footer and the closing magic (it was closed properly)."""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def data_lost(self) -> bool:
        """Some messages could not be read (lost indexes alone do not count)."""
        return any(s.data_lost for s in self.skipped)

    @property
    def damaged(self) -> bool:
        return bool(self.skipped) or not self.complete

    def summary(self) -> str:
        """One line: what was read and what was not."""
        state = "complete" if self.complete else "not closed (no footer)"
        skipped = "; ".join(str(s) for s in self.skipped[:3])
        more = f" (+{len(self.skipped) - 3} more)" if len(self.skipped) > 3 else ""
        tail = f"; skipped {skipped}{more}" if self.skipped else ""
        return f"{self.path.name}: {len(self.messages)} messages, {state}{tail}"


def _string(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise ValueError("string runs past its record")
    return bytes(buf[pos : pos + n]).decode(), pos + n


def _string_map(buf: bytes | memoryview, pos: int) -> dict[str, str]:
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    end = pos + n
    out = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise ValueError(f"unknown compression '{compression}'")


class _Walker:
    def __init__(self, result: Salvage, topics: Collection[str] | None):
        self.r = result
        self.topics = topics
        self.channels: dict[int, str] = {}
        self.raw: list[tuple[int, int, bytes, int]] = []  # channel, log_time, data, offset

    def records(self, buf: bytes, start: int, base: int, top: bool) -> None:
        """Walk the records of `buf` from `start`; `base` maps positions to file offsets."""
        pos, end = start, len(buf)
        while pos < end:
            if top and buf.startswith(MAGIC, pos) and pos + len(MAGIC) == end:
                return
            if end - pos < _REC.size:
                if top and MAGIC.startswith(buf[pos:]):
                    self.r.skipped.append(Skip(base + pos, end - pos, "truncated magic", False))
                else:
                    self.r.skipped.append(Skip(base + pos, end - pos, "truncated record header"))
                return
            op, length = _REC.unpack_from(buf, pos)
            body = pos + _REC.size
            if not 1 <= op <= OP_MAX:
                nxt = self.resync(buf, pos + 1) if top else end
                why = f"unknown opcode 0x{op:02x}"
                self.r.skipped.append(
                    Skip(base + pos, nxt - pos, why + ", searched for the next chunk")
                )
                pos = nxt
                continue
            if body + length > end:
                name = _OPNAMES.get(op, "record")
                missing = body + length - end
                why = f"truncated {name} ({missing} bytes missing)"
                self.r.skipped.append(Skip(base + pos, end - pos, why, op not in _INDEX_OPS))
                return
            try:
                self.record(op, buf, body, body + length, base)
            except (ValueError, struct.error, UnicodeDecodeError) as e:
                self.r.skipped.append(
                    Skip(base + pos, length, f"bad {_OPNAMES.get(op, 'record')}: {e}")
                )
            if op == OP_FOOTER and top:
                self.r.complete = buf[body + length :] == MAGIC
            pos = body + length

    def record(self, op: int, buf: bytes, pos: int, end: int, base: int) -> None:
        if op == OP_MESSAGE:
            cid, _seq, log_time, _pub = _MSG.unpack_from(buf, pos)
            self.raw.append((cid, log_time, buf[pos + _MSG.size : end], base + pos))
        elif op == OP_CHANNEL:
            cid, _sid = struct.unpack_from("<HH", buf, pos)
            topic, _ = _string(buf, pos + 4)
            self.channels[cid] = topic
        elif op == OP_CHUNK:
            data = self.chunk(buf, pos, end)
            self.records(data, 0, base + pos, top=False)
        elif op == OP_METADATA:
            name, p = _string(buf, pos)
            self.r.metadata[name] = _string_map(buf, p)

    @staticmethod
    def chunk(buf: bytes, pos: int, end: int) -> bytes:
        _t0, _t1, size, crc, clen = _CHUNK.unpack_from(buf, pos)
        p = pos + _CHUNK.size
        compression = bytes(buf[p : p + clen]).decode()
        p += clen
        (dlen,) = _U64.unpack_from(buf, p)
        p += 8
        if p + dlen > end:
            raise ValueError("chunk data runs past its record")
        try:
            data = _decompress(compression, buf[p : p + dlen], size)
        except ValueError:
            raise
        except Exception as e:  # the codecs raise their own error types
            raise ValueError(f"does not decompress ({type(e).__name__}: {e})") from e
        if len(data) != size:
            raise ValueError(f"decompressed to {len(data)} bytes, header says {size}")
        if crc and zlib.crc32(data) != crc:
            raise ValueError("CRC mismatch")
        return data

    def resync(self, buf: bytes, pos: int) -> int:
        """The offset of the next chunk record that decompresses and checks out (or the end)."""
        needle = bytes([OP_CHUNK])
        while True:
            pos = buf.find(needle, pos)
            if pos < 0 or len(buf) - pos < _REC.size:
                return len(buf)
            _, length = _REC.unpack_from(buf, pos)
            body = pos + _REC.size
            if body + length <= len(buf):
                try:
                    self.chunk(buf, body, body + length)
                    return pos
                except (ValueError, struct.error, UnicodeDecodeError):
                    pass
            pos += 1


def salvage(path: Path, topics: Collection[str] | None = None) -> Salvage:
    """Every readable message of the MCAP file at `path` (only `topics`, if given), in file
    order, with the list of what could not be read. Never raises on a bad file."""
    path = Path(path)
    result = Salvage(path)
    try:
        buf = path.read_bytes()
    except OSError as e:
        result.skipped.append(Skip(0, 0, f"cannot read: {e.strerror or e}"))
        return result
    walker = _Walker(result, topics)
    if buf.startswith(MAGIC):
        walker.records(buf, len(MAGIC), 0, top=True)
    else:
        nxt = walker.resync(buf, 0)
        why = "empty file" if not buf else "no MCAP magic, searched for the first chunk"
        result.skipped.append(Skip(0, nxt, why))
        walker.records(buf, nxt, 0, top=True)
    unknown = 0
    for cid, log_time, data, offset in walker.raw:
        topic = walker.channels.get(cid)
        if topic is None:
            unknown += 1
            continue
        if topics is not None and topic not in topics:
            continue
        try:
            result.messages.append(Message(topic, log_time, json.loads(data)))
        except ValueError as e:
            result.skipped.append(Skip(offset, len(data), f"message on {topic}: bad JSON ({e})"))
    if unknown:
        result.skipped.append(Skip(0, 0, f"{unknown} messages on channels whose record was lost"))
    return result
