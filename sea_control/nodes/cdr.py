"""Fast CDR encode/decode of the contract's per-sample ``sensor_msgs/JointState``.

rclpy's generated message classes validate every field on construction; at the
node graph's rates (450 Hz - 1 kHz, 5-8 messages per sample) that is most of a
node's CPU time. The per-sample topics have a fixed layout (the contract's
``joints`` and fields), so the nodes publish and take serialized bytes
(``publish(bytes)``, ``create_subscription(..., raw=True)``) through this
module instead. The bytes are standard XCDR1 little-endian CDR, identical in
content to what ``rclpy.serialization.serialize_message`` produces (checked in
``test/test_contract.py`` both ways), so any ROS tool reads them and the
recorder stores them unchanged. No rclpy import.

Examples
--------
>>> codec = JointStateCodec(["knee_motor", "environment_motor"], {"position": ["phi_a", "phi_j"]})
>>> data = codec.encode({"phi_a": 0.5, "phi_j": -1.0}, 2_000_000_123)
>>> codec.decode(data)
(2000000123, {'phi_a': 0.5, 'phi_j': -1.0})
"""
from __future__ import annotations

import struct
from typing import Dict, List, Mapping, Sequence, Tuple

_FIELDS = ("position", "velocity", "effort")
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


def _pad(n: int, a: int) -> int:
    """Padding that aligns body offset ``n`` to ``a``."""
    return (-n) % a


class JointStateCodec:
    """Encoder/decoder of one topic's JointState layout.

    Parameters
    ----------
    joints : list of str
        ``JointState.name``.
    fields : dict
        ``{field: [symbol, ...]}`` for each of position / velocity / effort used
        (each as long as ``joints``); the others are empty.
    """

    def __init__(self, joints: Sequence[str], fields: Mapping[str, Sequence[str]]) -> None:
        for f in fields:
            if f not in _FIELDS:
                raise ValueError(f"JointState has no field {f!r}: expected one of {', '.join(_FIELDS)}")
        self.joints = list(joints)
        self.fields = {f: list(fields.get(f, [])) for f in _FIELDS}
        # body after the stamp: frame_id "" and the names (fixed)
        body = bytearray()
        off = 8  # sec, nanosec
        body += _U32.pack(1) + b"\x00"
        off += 5
        p = _pad(off, 4)
        body += b"\x00" * p
        off += p
        body += _U32.pack(len(self.joints))
        off += 4
        for j in self.joints:
            s = j.encode() + b"\x00"
            p = _pad(off, 4)
            body += b"\x00" * p + _U32.pack(len(s)) + s
            off += p + 4 + len(s)
        # the double sequences: their offsets are fixed too
        self._layout: List[Tuple[str, int, int]] = []  # (field, pad before count, pad before data)
        fmt = ""
        for f in _FIELDS:
            n = len(self.fields[f])
            p4 = _pad(off, 4)
            off += p4 + 4
            p8 = _pad(off, 8) if n else 0
            off += p8 + 8 * n
            self._layout.append((f, p4, p8))
            fmt += "x" * p4 + "I" + "x" * p8 + "d" * n
        self._prefix = b"\x00\x01\x00\x00"
        self._names = bytes(body)
        self._tail = struct.Struct("<" + fmt)
        self._counts = [len(self.fields[f]) for f in _FIELDS]
        self._symbols = [s for f in _FIELDS for s in self.fields[f]]
        self._size = 4 + 8 + len(self._names) + self._tail.size

    def encode(self, values: Mapping[str, float], stamp_ns: int) -> bytes:
        """Serialized JointState stamped ``stamp_ns`` [ns] carrying ``values`` by symbol."""
        args: List[float] = []
        for f, n in zip(_FIELDS, self._counts):
            args.append(n)
            for s in self.fields[f]:
                args.append(float(values[s]))
        return (self._prefix + _STAMP.pack(int(stamp_ns // 1_000_000_000), int(stamp_ns % 1_000_000_000))
                + self._names + self._tail.pack(*args))

    def decode(self, data: bytes) -> Tuple[int, Dict[str, float]]:
        """``(stamp_ns, {symbol: value})``; raises ValueError if ``data`` has another layout."""
        # (padding bytes are not compared: rclpy leaves them uninitialised)
        if len(data) < self._size or data[:2] != b"\x00\x01":
            raise ValueError(f"JointState bytes do not match the contract layout (joints {self.joints}, "
                             f"{', '.join(f'{f}: {len(v)}' for f, v in self.fields.items())})")
        sec, nsec = _STAMP.unpack_from(data, 4)
        vals = self._tail.unpack_from(data, 12 + len(self._names))
        out: Dict[str, float] = {}
        i = 0
        for f, n in zip(_FIELDS, self._counts):
            if vals[i] != n:
                raise ValueError(f"JointState.{f} has {vals[i]} elements, expected {n} ({', '.join(self.fields[f])})")
            for k, s in enumerate(self.fields[f]):
                out[s] = vals[i + 1 + k]
            i += 1 + n
        return sec * 1_000_000_000 + nsec, out


def stamp_of(data: bytes) -> int:
    """``header.stamp`` [ns] of any serialized message that starts with a std_msgs/Header."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec
