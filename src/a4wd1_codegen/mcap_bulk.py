"""MCAP files of many messages of a fixed layout, laid out with numpy a block of rows at a time.

The generic writers (``mcap.writer.Writer``, ``mcap_ros2.writer.Writer``) encode and record one
message per Python call, about 1 ms per row of a log's 10 to 14 messages. A log's messages on
one topic all have one layout (the same fields, the same sequence lengths, the same strings), so
their CDR bytes are a fixed template with the numbers at fixed offsets: :class:`Cdr` builds the
template once per block and writes each field's column for every row at once; :class:`BulkWriter`
lays out the MCAP ``Message`` records of a block the same way, interleaves them row by row and
writes them as one compressed chunk with its message indexes.

The bytes are what the generic writers write: CDR little endian with the 4-byte encapsulation
header ``00 01 00 00``, each primitive aligned to its size counted from after that header, a
string as its uint32 length (with the terminating NUL) and its bytes, a sequence as its uint32
count and its elements (``tests/runtime/test_logs.py`` re-encodes every message of a file with
``mcap_ros2``'s encoder and compares the bytes). The file has the records of the MCAP
specification (https://mcap.dev/spec): header, schemas, channels and metadata, the chunks each
followed by its message indexes, the data end, then the summary (schemas, channels, statistics,
chunk and metadata indexes, summary offsets) and the footer, with CRCs; ``mcap``'s reader reads
it, indexed or streamed.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from typing import IO, Any

import numpy as np

#: the file's first and last 8 bytes
MAGIC = b"\x89MCAP0\r\n"
#: the MCAP opcodes written
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX, CHUNK_INDEX = 1, 2, 3, 4, 5, 6, 7, 8
STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END = 11, 12, 13, 14, 15
#: the fixed part of a Message record: opcode, length, channel id, sequence, log and publish time
_MESSAGE_HEAD = 1 + 8 + 2 + 4 + 8 + 8
#: the uncompressed size a chunk aims at [bytes]
CHUNK_BYTES = 1 << 20


def _compressor() -> tuple[str, Any]:
    """The chunk compression: zstd (``zstandard``, as the MCAP tools write; level 1: on these logs faster
    and no larger than the default 3), else lz4, else none."""
    try:
        import zstandard
        return "zstd", zstandard.ZstdCompressor(level=1).compress
    except ImportError:
        pass
    try:
        import lz4.frame
        return "lz4", lz4.frame.compress
    except ImportError:
        return "", bytes


def _columns(out: np.ndarray, offset: int, values: Any, dtype: str) -> None:
    """Write ``values`` (one row or a column per row of ``out``) little endian at ``offset``."""
    raw = np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<"))
    raw = raw.reshape(raw.shape[0], int(np.prod(raw.shape[1:]))) if raw.ndim else raw.reshape(1)
    raw = raw.view(np.uint8)
    out[:, offset:offset + raw.shape[-1]] = raw


class Cdr:
    """The CDR bytes of ``m`` messages of one layout, written field by field in the order of the
    message definition: :meth:`const` a value all rows share, :meth:`rows` a value per row, then
    :meth:`data` the (m, L) bytes."""

    _CODES = {"d": ("f8", 8), "q": ("i8", 8), "i": ("i4", 4), "I": ("u4", 4)}

    def __init__(self, m: int) -> None:
        self.m = m
        self._buf = bytearray(b"\x00\x01\x00\x00")  # CDR_LE
        self._cols: list[tuple[int, str, np.ndarray]] = []

    def _align(self, size: int) -> None:
        self._buf += bytes(-(len(self._buf) - 4) % size)

    def const(self, code: str, *values: float) -> Cdr:
        """Primitives (``d`` float64, ``q`` int64, ``i`` int32, ``I`` uint32) every row shares."""
        if values:
            self._align(self._CODES[code][1])
            self._buf += struct.pack(f"<{len(values)}{code}", *values)
        return self

    def rows(self, code: str, values: Any) -> Cdr:
        """Primitives per row: ``values`` (m,) or (m, c), written where the layout is now."""
        a = np.asarray(values)
        if a.shape[0] != self.m:
            raise ValueError(f"rows: {a.shape[0]} values for {self.m} messages")
        dtype, size = self._CODES[code]
        count = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
        if count:
            self._align(size)
            self._cols.append((len(self._buf), dtype, a.reshape(self.m, count)))
            self._buf += bytes(size * count)
        return self

    def string(self, text: str) -> Cdr:
        raw = text.encode("utf-8")
        self.const("I", len(raw) + 1)
        self._buf += raw + b"\0"
        return self

    def strings(self, texts: Sequence[str]) -> Cdr:
        self.const("I", len(texts))
        for s in texts:
            self.string(s)
        return self

    def stamp(self, ns: np.ndarray) -> Cdr:
        """A ``builtin_interfaces/Time`` per row from times [ns] (>= 0)."""
        ns = np.asarray(ns, dtype=np.int64)
        return self.rows("i", ns // 1_000_000_000).rows("I", ns % 1_000_000_000)

    def header(self, ns: np.ndarray, frame: str) -> Cdr:
        """A ``std_msgs/Header``: the stamps and the frame."""
        return self.stamp(ns).string(frame)

    def data(self) -> np.ndarray:
        out = np.empty((self.m, len(self._buf)), dtype=np.uint8)
        out[:] = np.frombuffer(bytes(self._buf), dtype=np.uint8)
        for offset, dtype, a in self._cols:
            _columns(out, offset, a, dtype)
        return out


def _string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return struct.pack("<I", len(raw)) + raw


def _map(pairs: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in pairs.items())
    return struct.pack("<I", len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


class BulkWriter:
    """One MCAP file on the binary stream ``f``: :meth:`schema`, :meth:`channel`,
    :meth:`metadata`, then :meth:`chunk` per block of messages, then :meth:`finish`."""

    def __init__(self, f: IO[bytes], profile: str = "ros2", library: str = "a4wd1_codegen") -> None:
        self._f = f
        self._pos = 0
        self._crc = 0
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._metadata = 0
        self._start: int | None = None
        self._end = 0
        self._compression, self._compress = _compressor()
        self._write(MAGIC + _record(HEADER, _string(profile) + _string(library)))

    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        rec = _record(SCHEMA, struct.pack("<H", sid) + _string(name) + _string(encoding)
                      + struct.pack("<I", len(data)) + data)
        self._schemas.append(rec)
        self._write(rec)
        return sid

    def channel(self, topic: str, encoding: str, schema_id: int) -> int:
        cid = len(self._channels) + 1
        rec = _record(CHANNEL, struct.pack("<HH", cid, schema_id) + _string(topic) + _string(encoding) + _map({}))
        self._channels.append(rec)
        self._counts[cid] = 0
        self._write(rec)
        return cid

    def metadata(self, name: str, pairs: Mapping[str, str]) -> None:
        rec = _record(METADATA, _string(name) + _map(pairs))
        self._metadata_indexes.append(_record(METADATA_INDEX, struct.pack("<QQ", self._pos, len(rec)) + _string(name)))
        self._metadata += 1
        self._write(rec)

    def chunk(self, groups: Sequence[tuple[int, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """One chunk of messages: ``groups`` of (channel id, rows (m,) increasing, log times (m,)
        [ns], data (m, L) bytes). A message's row (of the log it comes from) is its sequence number
        and its place: the chunk holds the messages row by row, within a row in the order of the
        groups. The publish time is the log time."""
        groups = [g for g in groups if len(g[1])]
        if not groups:
            return
        recs = []
        for cid, rows, t, data in groups:
            m, size = data.shape[0], _MESSAGE_HEAD + data.shape[1]
            rec = np.empty((m, size), dtype=np.uint8)
            rec[:, 0] = MESSAGE
            _columns(rec, 1, np.uint64(size - 9), "u8")
            _columns(rec, 9, np.uint16(cid), "u2")
            _columns(rec, 11, rows, "u4")
            _columns(rec, 15, t, "u8")
            _columns(rec, 23, t, "u8")
            rec[:, _MESSAGE_HEAD:] = data
            recs.append(rec)
        every = np.unique(np.concatenate([g[1] for g in groups]))
        place = [np.searchsorted(every, g[1]) for g in groups]  # each message's row among the chunk's
        if len(groups) > 62:
            raise ValueError(f"chunk: {len(groups)} groups, at most 62")
        mask = np.zeros(every.size, dtype=np.int64)
        for j, u in enumerate(place):
            mask[u] += 1 << j
        masks, kind = np.unique(mask, return_inverse=True)  # the rows with the same groups
        kind = kind.reshape(-1).astype(np.int64)
        kinds = [[(int(b) >> j) & 1 for j in range(len(groups))] for b in masks]
        column = np.zeros((len(groups), len(kinds)), dtype=np.int64)  # a group's message's offset in its row
        width = np.zeros(len(kinds), dtype=np.int64)
        blocks: list[tuple[list[int], bytes, int]] = []
        for c, has in enumerate(kinds):
            us = np.flatnonzero(kind == c)
            parts = []
            for j in np.flatnonzero(has).tolist():
                column[j, c] = width[c]
                parts.append(recs[j][np.searchsorted(place[j], us)])
                width[c] += recs[j].shape[1]
            blocks.append((us.tolist(), np.concatenate(parts, axis=1).tobytes(), int(width[c])))
        if len(blocks) == 1:
            raw = blocks[0][1]
        else:  # the rows of each kind back in their order
            pieces: list[bytes] = [b""] * every.size
            for where, block, w in blocks:
                for i, row in enumerate(where):
                    pieces[row] = block[i * w:(i + 1) * w]
            raw = b"".join(pieces)
        row_start = np.cumsum(width[kind]) - width[kind]
        at = [row_start[u] + column[j, kind[u]] for j, u in enumerate(place)]  # each message's offset in the chunk
        first = min(int(g[2][0]) for g in groups)
        last = max(int(g[2][-1]) for g in groups)
        packed = self._compress(raw)
        body = (struct.pack("<QQQI", first, last, len(raw), zlib.crc32(raw))
                + _string(self._compression) + struct.pack("<Q", len(packed)))
        chunk_start = self._pos
        self._write(struct.pack("<BQ", CHUNK, len(body) + len(packed)) + body)
        self._write(packed)
        chunk_length = self._pos - chunk_start
        index_start = self._pos
        offsets = {}
        for (cid, _, t, _), where in zip(groups, at):
            pairs = np.empty((len(t), 2), dtype="<u8")
            pairs[:, 0], pairs[:, 1] = t, where
            offsets[cid] = self._pos
            self._write(_record(MESSAGE_INDEX, struct.pack("<HI", cid, pairs.nbytes) + pairs.tobytes()))
            self._counts[cid] += pairs.shape[0]
        index_offsets = b"".join(struct.pack("<HQ", c, o) for c, o in offsets.items())
        self._chunk_indexes.append(_record(CHUNK_INDEX, struct.pack("<QQQQ", first, last, chunk_start, chunk_length)
                                           + struct.pack("<I", len(index_offsets)) + index_offsets
                                           + struct.pack("<Q", self._pos - index_start) + _string(self._compression)
                                           + struct.pack("<QQ", len(packed), len(raw))))
        self._start = first if self._start is None else min(self._start, first)
        self._end = max(self._end, last)

    def finish(self) -> None:
        """The data end, the summary and the footer."""
        self._write(_record(DATA_END, struct.pack("<I", self._crc)))
        summary_start = self._pos
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in self._counts.items())
        stats = _record(STATISTICS, struct.pack("<QHIIIIQQ", sum(self._counts.values()), len(self._schemas),
                                                len(self._channels), 0, self._metadata, len(self._chunk_indexes),
                                                self._start or 0, self._end)
                        + struct.pack("<I", len(counts)) + counts)
        summary, offsets = b"", b""
        for opcode, recs in ((SCHEMA, self._schemas), (CHANNEL, self._channels), (STATISTICS, [stats]),
                             (CHUNK_INDEX, self._chunk_indexes), (METADATA_INDEX, self._metadata_indexes)):
            if recs:
                group = b"".join(recs)
                offsets += _record(SUMMARY_OFFSET, struct.pack("<BQQ", opcode, summary_start + len(summary), len(group)))
                summary += group
        offset_start = summary_start + len(summary)
        summary += offsets
        head = struct.pack("<BQQQ", FOOTER, 20, summary_start, offset_start)
        self._f.write(summary + head + struct.pack("<I", zlib.crc32(head, zlib.crc32(summary))) + MAGIC)
