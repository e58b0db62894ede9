"""A small XDF writer for test fixtures, written from the XDF 1.0 specification.

The specification (github.com/sccn/xdf/wiki/Specifications): a file is the magic bytes
``XDF:`` followed by chunks. Every chunk is

    NumLengthBytes (uint8: 1, 4 or 8) | Length (uint, little-endian, NumLengthBytes wide;
    counts the tag and the content) | Tag (uint16) | content

with the tags 1 FileHeader (XML), 2 StreamHeader (uint32 stream id + XML), 3 Samples
(uint32 stream id, a variable-length sample count, then per sample a TimeStampBytes byte
(0 or 8), an optional float64 timestamp and the values), 4 ClockOffset (uint32 stream
id, float64 collection time, float64 offset value), 5 Boundary (16-byte UUID) and 6
StreamFooter (uint32 stream id + XML). Numeric values are little-endian; a string value
is a variable-length byte count followed by its UTF-8 bytes. A variable-length int is
one byte giving its width (1, 4 or 8) followed by the value in that width.

Only what the tests need: no compression, one Samples chunk per `samples` call.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

MAGIC = b"XDF:"
TAG_FILE_HEADER = 1
TAG_STREAM_HEADER = 2
TAG_SAMPLES = 3
TAG_CLOCK_OFFSET = 4
TAG_BOUNDARY = 5
TAG_STREAM_FOOTER = 6
BOUNDARY_UUID = bytes.fromhex("4321b1e0ab6f3f4ca7fcdf3c6c4b7ba9")

FORMATS = {
    "float32": "<f4",
    "double64": "<f8",
    "int8": "<i1",
    "int16": "<i2",
    "int32": "<i4",
    "int64": "<i8",
}


def varlen(n: int) -> bytes:
    """A variable-length unsigned int: a width byte (1, 4 or 8) and the value."""
    if n < 0:
        raise ValueError("varlen ints are unsigned")
    if n <= 0xFF:
        return b"\x01" + struct.pack("<B", n)
    if n <= 0xFFFFFFFF:
        return b"\x04" + struct.pack("<I", n)
    return b"\x08" + struct.pack("<Q", n)


def chunk(tag: int, content: bytes) -> bytes:
    """One chunk: its length (of tag + content) as a varlen int, the tag, the content."""
    return varlen(len(content) + 2) + struct.pack("<H", tag) + content


@dataclass
class Stream:
    """What the writer needs to know about one stream."""

    stream_id: int
    name: str
    type: str
    channel_format: str
    nominal_srate: float
    labels: Sequence[str] | None = None
    channel_count: int = 1
    timestamps: list[float] = field(default_factory=list)

    def header_xml(self) -> str:
        channels = ""
        if self.labels is not None:
            channels = "<channels>" + "".join(
                f"<channel><label>{escape(lab)}</label></channel>" for lab in self.labels
            ) + "</channels>"
        return (
            '<?xml version="1.0"?><info>'
            f"<name>{escape(self.name)}</name><type>{escape(self.type)}</type>"
            f"<channel_count>{self.channel_count}</channel_count>"
            f"<nominal_srate>{self.nominal_srate!r}</nominal_srate>"
            f"<channel_format>{self.channel_format}</channel_format>"
            f"<uid>test-{self.stream_id}</uid><created_at>0</created_at>"
            f"<desc>{channels}</desc></info>"
        )

    def footer_xml(self) -> str:
        first = self.timestamps[0] if self.timestamps else 0.0
        last = self.timestamps[-1] if self.timestamps else 0.0
        return (
            '<?xml version="1.0"?><info>'
            f"<first_timestamp>{first!r}</first_timestamp>"
            f"<last_timestamp>{last!r}</last_timestamp>"
            f"<sample_count>{len(self.timestamps)}</sample_count></info>"
        )


class XdfWriter:
    """Build an XDF file in memory chunk by chunk, then `save` it.

    >>> w = XdfWriter()
    >>> sid = w.add_stream("Acc", "IMU", "float32", 50.0, labels=["x", "y"])
    >>> w.samples(sid, [0.0, 0.02], [[1.0, 2.0], [3.0, 4.0]])
    >>> w.to_bytes()[:4]
    b'XDF:'
    """

    def __init__(self) -> None:
        self._parts: list[bytes] = [
            MAGIC,
            chunk(TAG_FILE_HEADER,
                  b'<?xml version="1.0"?><info><version>1.0</version></info>'),
        ]
        self._streams: dict[int, Stream] = {}

    def add_stream(self, name: str, type: str, channel_format: str, nominal_srate: float,
                   *, labels: Sequence[str] | None = None, channel_count: int | None = None,
                   stream_id: int | None = None) -> int:
        """Write a StreamHeader chunk; returns the stream id."""
        if channel_format != "string" and channel_format not in FORMATS:
            raise ValueError(f"unknown channel format {channel_format}")
        sid = stream_id if stream_id is not None else len(self._streams) + 1
        count = channel_count or (len(labels) if labels is not None else 1)
        stream = Stream(sid, name, type, channel_format, nominal_srate, labels, count)
        self._streams[sid] = stream
        self._parts.append(chunk(TAG_STREAM_HEADER,
                                 struct.pack("<I", sid) + stream.header_xml().encode()))
        return sid

    def samples(self, stream_id: int, timestamps: Sequence[float | None],
                values: Sequence[Sequence] | np.ndarray) -> None:
        """Write one Samples chunk; a timestamp of None is omitted (TimeStampBytes = 0)."""
        stream = self._streams[stream_id]
        body = [struct.pack("<I", stream_id), varlen(len(timestamps))]
        for ts, row in zip(timestamps, values, strict=True):
            if ts is None:
                body.append(b"\x00")
            else:
                body.append(b"\x08" + struct.pack("<d", float(ts)))
                stream.timestamps.append(float(ts))
            if stream.channel_format == "string":
                row = [row] if isinstance(row, str) else row
                for value in row:
                    raw = str(value).encode("utf-8")
                    body.append(varlen(len(raw)) + raw)
            else:
                arr = np.asarray(row, dtype=FORMATS[stream.channel_format]).reshape(-1)
                if arr.size != stream.channel_count:
                    raise ValueError("wrong number of values in a sample")
                body.append(arr.tobytes())
        self._parts.append(chunk(TAG_SAMPLES, b"".join(body)))

    def clock_offset(self, stream_id: int, collection_time: float, offset_value: float) -> None:
        self._parts.append(chunk(TAG_CLOCK_OFFSET, struct.pack(
            "<Idd", stream_id, collection_time, offset_value)))

    def boundary(self) -> None:
        self._parts.append(chunk(TAG_BOUNDARY, BOUNDARY_UUID))

    def to_bytes(self) -> bytes:
        footers = [chunk(TAG_STREAM_FOOTER, struct.pack("<I", s.stream_id)
                         + s.footer_xml().encode()) for s in self._streams.values()]
        return b"".join(self._parts + footers)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_bytes(self.to_bytes())
        return path
