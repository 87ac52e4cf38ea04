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
from typing import Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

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
        segs: List[Tuple[int, int]] = []  # the non-padding byte ranges of ``body``
        off = 8  # sec, nanosec
        body += _U32.pack(1) + b"\x00"
        segs.append((0, 5))
        off += 5
        p = _pad(off, 4)
        body += b"\x00" * p
        off += p
        segs.append((len(body), len(body) + 4))
        body += _U32.pack(len(self.joints))
        off += 4
        for j in self.joints:
            s = j.encode() + b"\x00"
            p = _pad(off, 4)
            body += b"\x00" * p
            segs.append((len(body), len(body) + 4 + len(s)))
            body += _U32.pack(len(s)) + s
            off += p + 4 + len(s)
        self._name_segs = _merge(segs)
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
        """``(stamp_ns, {symbol: value})``; raises ValueError if ``data`` has another layout, or other
        joint names or the contract's in another order (one comparison of the name bytes, which a layout fixes)."""
        # (padding bytes are not compared: rclpy leaves them uninitialised)
        if data[:2] != b"\x00\x01":
            raise ValueError(self._layout_error())
        names = data[12:12 + len(self._names)]
        if names != self._names and any(names[a:b] != self._names[a:b] for a, b in self._name_segs):
            raise ValueError(self._names_error(data))
        if len(data) < self._size:
            raise ValueError(self._layout_error())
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

    def _layout_error(self) -> str:
        return (f"JointState bytes do not match the contract layout (joints {self.joints}, "
                f"{', '.join(f'{f}: {len(v)}' for f, v in self.fields.items())})")

    def _names_error(self, data: bytes) -> str:
        """Why the frame_id / name bytes differ from the contract's: what arrived, what was expected."""
        got = read_names(data)
        if got is None:
            return self._layout_error()
        frame_id, names = got
        if frame_id:
            return f"JointState header.frame_id is {frame_id!r}, expected '' (joints {self.joints})"
        return f"JointState.name is {names}: expected {self.joints}, in this order (the contract's)"


def _merge(segs: Sequence[Tuple[int, int]]) -> List[Tuple[int, int]]:
    """Adjacent ``(start, end)`` ranges joined."""
    out: List[Tuple[int, int]] = []
    for a, b in segs:
        if out and out[-1][1] == a:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


class JointStateFields(NamedTuple):
    """Every field of a serialized JointState, as :func:`read_joint_state` decodes it."""

    stamp_ns: int
    frame_id: str
    name: List[str]
    position: List[float]
    velocity: List[float]
    effort: List[float]


def _read_names_at(data: bytes) -> Tuple[str, List[str], int]:
    """``(header.frame_id, name, body offset after the names)`` of a serialized JointState."""
    def string(off: int) -> Tuple[str, int]:  # off: body offset (after the 4-byte encapsulation header)
        off += _pad(off, 4)
        (n,) = _U32.unpack_from(data, 4 + off)
        raw = bytes(data[8 + off:8 + off + n])
        if len(raw) != n:
            raise IndexError("string beyond the end of the message")
        return raw.rstrip(b"\x00").decode(), off + 4 + n

    frame_id, off = string(8)
    off += _pad(off, 4)
    (count,) = _U32.unpack_from(data, 4 + off)
    off += 4
    names = []
    for _ in range(count):
        name, off = string(off)
        names.append(name)
    return frame_id, names, off


def read_names(data: bytes) -> Optional[Tuple[str, List[str]]]:
    """``(header.frame_id, name)`` of a serialized JointState, or None where the bytes hold no
    readable names (for error messages and layout checks: not on the per-sample path).

    >>> c = JointStateCodec(["a", "bc"], {"position": ["x", "y"]})
    >>> read_names(c.encode({"x": 0.0, "y": 1.0}, 0))
    ('', ['a', 'bc'])
    >>> read_names(b"\\x00\\x01\\x00\\x00") is None
    True
    """
    try:
        frame_id, names, _ = _read_names_at(data)
    except (struct.error, UnicodeDecodeError, IndexError):
        return None
    return frame_id, names


def read_joint_state(data: bytes) -> JointStateFields:
    """Every field of any little-endian CDR sensor_msgs/msg/JointState, whatever its layout (one walk).

    The general decoder, for bags and messages that need not follow the contract; the nodes use
    :class:`JointStateCodec`. Raises ValueError for big-endian CDR, and ``struct.error`` /
    IndexError / UnicodeDecodeError for bytes that are not a JointState.

    >>> c = JointStateCodec(["a", "bc"], {"position": ["x", "y"], "effort": ["u", "w"]})
    >>> read_joint_state(c.encode({"x": 0.0, "y": 1.0, "u": 2.5, "w": -1.0}, 7))
    JointStateFields(stamp_ns=7, frame_id='', name=['a', 'bc'], position=[0.0, 1.0], velocity=[], effort=[2.5, -1.0])
    """
    if data[1] != 1:
        raise ValueError("big-endian CDR is not supported")
    sec, nsec = _STAMP.unpack_from(data, 4)
    frame_id, names, off = _read_names_at(data)
    arrays: List[List[float]] = []
    for _ in _FIELDS:
        off += _pad(off, 4)
        (n,) = _U32.unpack_from(data, 4 + off)
        off += 4
        if n:
            off += _pad(off, 8)
            arrays.append(list(struct.unpack_from(f"<{n}d", data, 4 + off)))
            off += 8 * n
        else:
            arrays.append([])
    return JointStateFields(sec * 1_000_000_000 + nsec, frame_id, names, *arrays)


def stamp_of(data: bytes) -> int:
    """``header.stamp`` [ns] of any serialized message that starts with a std_msgs/Header."""
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec
