"""A minimal FIT activity writer, for tests only (fitdecode reads, nothing here writes FIT).

Writes the FIT protocol by the SDK's documentation: a 14-byte header with
its CRC, a ``file_id`` message, one definition and one data message per
``record`` (global message 20), and the file CRC.  Missing values are
written as the protocol's invalid values, which decoders report as None.
"""
from __future__ import annotations

import math
import struct

FIT_EPOCH_POSIX_S = 631065600  # 1989-12-31T00:00:00Z
_CRC_TABLE = (0x0000, 0xCC01, 0xD801, 0x1400, 0xF001, 0x3C00, 0x2800, 0xE401,
              0xA001, 0x6C00, 0x7800, 0xB401, 0x5000, 0x9C01, 0x8801, 0x4400)


def fit_crc(data: bytes, crc: int = 0) -> int:
    """The FIT SDK's CRC-16."""
    for byte in data:
        tmp = _CRC_TABLE[crc & 0xF]
        crc = ((crc >> 4) & 0x0FFF) ^ tmp ^ _CRC_TABLE[byte & 0xF]
        tmp = _CRC_TABLE[crc & 0xF]
        crc = ((crc >> 4) & 0x0FFF) ^ tmp ^ _CRC_TABLE[(byte >> 4) & 0xF]
    return crc


def _value(x, scale, offset, invalid, lo, hi):
    if x is None or not math.isfinite(x):
        return invalid
    return min(max(int(round((x + offset) * scale)), lo), hi)


# (field number, size, base type, struct code)
_RECORD_FIELDS = ((253, 4, 0x86, "I"), (0, 4, 0x85, "i"), (1, 4, 0x85, "i"), (78, 4, 0x86, "I"),
                  (7, 2, 0x84, "H"), (3, 1, 0x02, "B"), (4, 1, 0x02, "B"))


def write_fit(points, time0_posix_s: float = 1.5e9) -> bytes:
    """FIT bytes of `points`: dicts with lat, lon [deg] and optional ele [m], t [s], power, hr, cad.

    Elevation goes to ``enhanced_altitude`` (scale 5, offset 500).
    """
    body = bytearray()
    # file_id: type = activity (4)
    body += struct.pack("<BBBHB", 0x40, 0, 0, 0, 1) + bytes((0, 1, 0x00))
    body += struct.pack("<BB", 0x00, 4)
    # record definition, local message 1
    body += struct.pack("<BBBHB", 0x41, 0, 0, 20, len(_RECORD_FIELDS))
    for num, size, base, _ in _RECORD_FIELDS:
        body += bytes((num, size, base))
    semi = 2**31 / 180.0
    for i, p in enumerate(points):
        t = p.get("t", float(i))
        values = (
            _value(time0_posix_s + t - FIT_EPOCH_POSIX_S, 1, 0, 0xFFFFFFFF, 0, 0xFFFFFFFE),
            _value(p.get("lat"), semi, 0, 0x7FFFFFFF, -0x7FFFFFFF, 0x7FFFFFFE),
            _value(p.get("lon"), semi, 0, 0x7FFFFFFF, -0x7FFFFFFF, 0x7FFFFFFE),
            _value(p.get("ele"), 5, 500, 0xFFFFFFFF, 0, 0xFFFFFFFE),
            _value(p.get("power"), 1, 0, 0xFFFF, 0, 0xFFFE),
            _value(p.get("hr"), 1, 0, 0xFF, 0, 0xFE),
            _value(p.get("cad"), 1, 0, 0xFF, 0, 0xFE),
        )
        body += bytes((0x01,)) + struct.pack("<" + "".join(f[3] for f in _RECORD_FIELDS), *values)
    header = struct.pack("<BBHI4s", 14, 0x20, 2132, len(body), b".FIT")
    header += struct.pack("<H", fit_crc(header))
    data = header + bytes(body)
    return data + struct.pack("<H", fit_crc(data))
