"""A corrupted message or record in an MCAP bag is named by its place: file, topic, message number,
log time and byte offset, and what was expected there.

Session 19 (review s18_c, B16): a bit flip gave ``is not a readable MCAP file ('utf-8' codec can't
decode byte 0x96 in position 98: invalid start byte)``, a damaged chunk ``damaged chunk (chunk CRC
mismatch)``, sea_analyze counted an undecodable message ("1 undecodable") without saying which, and
sea_replay refused one naming its topic only. The bags are real MCAP files written by the project's
writer (:class:`sea_control.bagio.BagWriter`) with rclpy-serialised messages; the bytes are then
flipped in the file, inside one message's CDR payload (in a chunk whose CRC is 0, "not computed",
which MCAP allows: with a CRC the chunk is refused as a whole) or in the record structure.
Each test fails on the old code.
"""
from __future__ import annotations

import json
import struct
import sys
from pathlib import Path
from typing import List, Tuple

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import analyze, joint_state_bytes  # noqa: E402

from sea_control.bagio import BagError, BagReader, BagWriter  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DT = 2_222_222  # ns, 450 Hz
JOINTS = ["knee_motor", "environment_motor"]   # /osl/measurement's, in the contract
N = 300


def _write(bag: Path, n: int = N, compression: str = "none") -> Path:
    """A bag of ``n`` /osl/measurement samples and as many /clock messages; small uncompressed chunks."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    w = BagWriter(bag, chunk_size=4096, flush_period_s=3600.0, compression=compression).open()
    try:
        a = w.add_topic("/osl/measurement", "sensor_msgs/msg/JointState", {"depth": 100})
        b = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", {"depth": 1})
        w.record_parameters("plant_sim", {"model": "osl_testbed", "nominal.T_s": 1 / 450})
        for k in range(n):
            w.write(a, joint_state_bytes(k * DT, JOINTS, [0.1 * k, -0.1 * k], [0.0, 1.0]), 10**9 + k * DT, sequence=k + 1)
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(k * DT, 10**9)
            w.write(b, serialize_message(c), 10**9 + k * DT, sequence=k + 1)
    finally:
        w.close()
    return next(bag.glob("*.mcap"))


def _records(data: bytes) -> List[Tuple[int, int, int]]:
    """(opcode, byte offset, body length) of the top-level records, to the footer."""
    pos, out = 8, []
    while pos + 9 <= len(data):
        op, ln = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        out.append((op, pos, ln))
        if op == 0x02:
            break
        pos += 9 + ln
    return out


def _chunk_of(data: bytes, payload_at: int) -> int:
    """Byte offset of the chunk record holding file byte ``payload_at``."""
    return next(p for op, p, ln in _records(data) if op == 0x06 and p < payload_at < p + 9 + ln)


def test_where_gives_file_topic_number_log_time_and_byte_offset(tmp_path: Path) -> None:
    """The bagio API: ``where`` / ``locate`` of a message, checked against the raw file bytes."""
    f = _write(tmp_path / "bag")
    data = f.read_bytes()
    r = BagReader(tmp_path / "bag")
    m = [x for x in r.messages(["/osl/measurement"])][150]
    p = r.locate(m)
    assert (p.number, p.topic_number) == (301, 151), p   # /osl/measurement and /clock alternate
    at = data.find(m.data)
    assert p.chunk_at == _chunk_of(data, at)
    assert p.chunk_at + 9 + 40 + p.payload_at == at   # an uncompressed chunk: its records follow a 40-byte head
    assert r.where(m) == (f"message 301 of {2 * N} in {f} (151 of {N} on /osl/measurement), log time {m.log_time_ns} ns, "
                          f"its {len(m.data)} serialised bytes at byte {p.payload_at} of the decompressed chunk at byte "
                          f"{p.chunk_at}")
    e = r.message_error(m, "a message is not a valid sensor_msgs/msg/JointState (x)", "a JointState")
    assert isinstance(e, BagError) and str(e) == ("/osl/measurement: a message is not a valid sensor_msgs/msg/JointState (x): "
                                                  f"expected a JointState; {r.where(m)}")


def test_locate_all_finds_several_messages_in_one_pass(tmp_path: Path) -> None:
    """``locate_all`` / ``where_all`` (sea_analyze's one extra pass for the first undecodable message of every
    topic; it made one pass per topic) give what ``locate`` / ``where`` give one by one, in the order asked,
    and None / "not found again" for a message the file does not hold."""
    from sea_control.bagio import BagMessage

    _write(tmp_path / "bag")
    r = BagReader(tmp_path / "bag")
    meas = [x for x in r.messages(["/osl/measurement"])]
    clock = [x for x in r.messages(["/clock"])]
    ghost = BagMessage("/osl/measurement", meas[0].msgtype, meas[3].log_time_ns, 0, 0, b"not stored")
    asked = [clock[7], meas[150], ghost, meas[2]]
    got = r.locate_all(asked)
    assert got == [r.locate(m) for m in asked] and got[2] is None and None not in (got[0], got[1], got[3]), got
    assert [p.topic_number for p in (got[0], got[1], got[3])] == [8, 151, 3], got
    places = r.where_all(asked)
    assert places == [r.where(m) for m in asked] and "not found again" in places[2], places


def _stored(f: Path, k: int) -> bytes:
    """The bytes of /osl/measurement sample k as stored (rclpy leaves its alignment padding unset, so
    serialising the same message again may give other padding bytes)."""
    return [m.data for m in BagReader(f).messages(["/osl/measurement"])][k]


def _flip_in_payload(f: Path, k: int) -> Tuple[int, int]:
    """Corrupt /osl/measurement sample k in the file: a byte of its first joint name becomes 0xff (not
    UTF-8), and its chunk's CRC is set to 0 ("not computed"). Returns (payload offset in the file, chunk offset)."""
    good = _stored(f, k)
    data = bytearray(f.read_bytes())
    at = bytes(data).find(good)
    assert at > 0
    name_at = at + good.index(b"knee_motor")
    data[name_at + 2] = 0xFF
    c = _chunk_of(bytes(data), at)
    data[c + 9 + 24:c + 9 + 28] = bytes(4)   # chunk body: start, end, uncompressed size (8 each), then the CRC
    f.write_bytes(bytes(data))
    return at, c


def test_a_flipped_cdr_byte_is_skipped_by_sea_analyze_and_named_by_its_place(tmp_path: Path) -> None:
    """sea_analyze skips and counts an undecodable per-sample message (status 0); the header and
    summary.json now say which one it is and where (it was "1 undecodable" only)."""
    f = _write(tmp_path / "bag")
    at, c = _flip_in_payload(f, 150)
    r = analyze(str(tmp_path / "bag"), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    t = s["topics"]["/osl/measurement"]
    assert t["undecodable"] == 1, t
    where = (f"message 301 of {2 * N} in {f} (151 of {N} on /osl/measurement), log time {10**9 + 150 * DT} ns, its "
             f"{len(joint_state_bytes(0, JOINTS, [0.0, 0.0], [0.0, 1.0]))} serialised bytes at byte {at - c - 49} of the "
             f"decompressed chunk at byte {c} (UnicodeDecodeError: 'utf-8' codec can't decode byte 0xff")
    assert t["undecodable_first"].startswith(where), t["undecodable_first"]
    assert f"1 undecodable /osl/measurement message(s) skipped, the first: {where}" in r.stdout, r.stdout[:3000]


def test_every_message_undecodable_is_refused_by_sea_analyze_naming_the_first(tmp_path: Path) -> None:
    """Status 2 and one line: no /osl/measurement message can be used, and the first is named by its place."""
    f = _write(tmp_path / "bag", n=3)
    places = [_flip_in_payload(f, k) for k in range(3)]
    r = analyze(str(tmp_path / "bag"), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    err = r.stderr.strip()
    at, c = places[0]
    assert len(err.splitlines()) == 1 and err.startswith("sea_analyze: error: /osl/measurement: no message matches"), err
    assert err.endswith(f"; the first: message 1 of 6 in {f} (1 of 3 on /osl/measurement), log time {10**9} ns, its "
                        f"{len(joint_state_bytes(0, JOINTS, [0.0, 0.0], [0.0, 1.0]))} serialised bytes at byte "
                        f"{at - c - 49} of the decompressed chunk at byte {c}"), err


def test_sea_replay_names_the_place_of_a_damaged_message(tmp_path: Path) -> None:
    """sea_replay's decoder refuses a message that is not a JointState (its BagError is sea_replay's
    one-line status-2 reason): it named the topic only."""
    from sea_control.analysis.replay import _columns
    from sea_control.contract import load_contract

    t = load_contract().topic("/rfsea/measurement")
    sizes = {fl: len(v.symbols) for fl, v in t.fields.items()}
    arrs = {fl: [1.0] * sizes.get(fl, 0) for fl in ("position", "velocity", "effort")}
    good = joint_state_bytes(0, t.joints, arrs["position"], arrs["velocity"], arrs["effort"])
    w = BagWriter(tmp_path / "b", compression="none").open()
    try:
        cid = w.add_topic(t.name, t.type)
        w.write(cid, good, 5)
        w.write(cid, good[:-12], 7)   # cut: the last array runs past the message
    finally:
        w.close()
    r = BagReader(tmp_path / "b")
    with pytest.raises(BagError) as e:
        _columns(r, [t.name])
    msg = str(e.value)
    assert msg.startswith(f"{t.name}: a message is not a valid sensor_msgs/msg/JointState (struct.error: "), msg
    cut = list(r.messages())[1]
    p = r.locate(cut)
    raw = r.mcap_path.read_bytes()
    assert raw[p.chunk_at + 49 + p.payload_at:][:len(cut.data)] == cut.data   # the byte offset is right
    assert msg.endswith(f": expected a little-endian CDR JointState, as the recorder stores it; message 2 of 2 in "
                        f"{r.mcap_path} (2 of 2 on {t.name}), log time 7 ns, its {len(good) - 12} serialised bytes at "
                        f"byte {p.payload_at} of the decompressed chunk at byte {p.chunk_at}"), msg


def test_a_damaged_record_before_any_message_is_named_by_its_byte(tmp_path: Path) -> None:
    """The first records (the parameters' metadata record, the first chunk's frame) damaged: nothing is
    readable, sea_analyze exits 2 with one line naming the record, its byte offset and what was expected
    (it was the decoder's own error: "('utf-8' codec can't decode byte 0x96 in position 14 ...)")."""
    f = _write(tmp_path / "bag")
    data = bytes(f.read_bytes())
    recs = _records(data)
    meta = next(p for op, p, ln in recs if op == 0x0C)
    chunk = next(p for op, p, ln in recs if op == 0x06)
    cases = []
    d = bytearray(data)
    d[meta + 9 + 4 + len("sea_control.parameters") + 4 + 4 + 2] = 0x96   # inside the first key (a node name)
    cases.append((d, f"the metadata record at byte {meta} is damaged (UnicodeDecodeError: 'utf-8' codec can't decode "
                     f"byte 0x96", "expected a valid MCAP metadata record there (nothing before it holds a message)"))
    d = bytearray(data)
    d[chunk + 1:chunk + 9] = b"\xff" * 8
    cases.append((d, f"the chunk record at byte {chunk} is damaged (ValueError: record length 18446744073709551615 is "
                     "implausible)", "expected a valid MCAP chunk record there"))
    for i, (d, what, expected) in enumerate(cases):
        g = tmp_path / f"d{i}.mcap"
        g.write_bytes(bytes(d))
        with pytest.raises(BagError) as e:
            BagReader(g)
        assert str(e.value).startswith(f"{g} is not a readable MCAP file: {what}") and expected in str(e.value), str(e.value)
        r = analyze(str(g), "--out", str(tmp_path / f"an{i}"))
        assert r.returncode == 2 and r.stderr.strip() == f"sea_analyze: error: {e.value}", r.stderr


def test_a_damaged_chunk_or_record_later_is_named_by_its_byte(tmp_path: Path) -> None:
    """Damage after the first chunk: the bag is read around it (as before) and the recovery reason,
    which sea_analyze prints after TRUNCATED, names the chunk's byte offset, the CRCs and the log
    times of the messages lost. A record length damaged inside a chunk without a CRC was read on
    silently (a garbled message yielded, the rest of the chunk dropped): now that chunk is counted damaged."""
    for comp in ("none", "zstd"):
        f = _write(tmp_path / comp, compression=comp)
        data = bytes(f.read_bytes())
        chunks = [(p, ln) for op, p, ln in _records(data) if op == 0x06]
        p, ln = chunks[len(chunks) // 2]
        d = bytearray(data)
        d[p + 9 + ln - 10] ^= 0x01                       # one bit of the chunk's (compressed) records
        bad = f.parent / "bad.mcap"
        bad.write_bytes(bytes(d))
        rec = BagReader(bad).recovery
        start, end = struct.unpack_from("<QQ", data, p + 9)
        assert rec.chunks_damaged == 1 and rec.reason.startswith(f"damaged chunk at byte {p} ("), rec.reason
        assert rec.reason.endswith(f"; its messages were logged {start}..{end} ns)"), rec.reason
        if comp == "none":                               # zstd finds the damage itself ("Data corruption detected")
            crc = struct.unpack_from("<I", data, p + 9 + 24)[0]
            assert rec.reason.startswith(f"damaged chunk at byte {p} (chunk CRC mismatch: its records' CRC-32 is 0x") \
                and f"expected the recorded 0x{crc:08x}" in rec.reason, rec.reason
        r = analyze(str(bad), "--out", str(tmp_path / f"an_{comp}"), "--no-plots")
        assert r.returncode == 0 and f"TRUNCATED: {rec.reason}" in r.stdout, r.stdout[:2000]

    g = _write(tmp_path / "flat")                     # uncompressed: a message record's length inside a chunk
    good, last = _stored(g, 150), _stored(g, N - 1)
    data = bytearray(g.read_bytes())
    at = bytes(data).find(good)
    c = _chunk_of(bytes(data), at)
    data[at - 22 - 8:at - 22] = struct.pack("<Q", 10**6)   # its record length: past the chunk's end
    data[c + 9 + 24:c + 9 + 28] = bytes(4)                 # no CRC ("not computed")
    g.write_bytes(bytes(data))
    r2 = BagReader(g.parent)
    rec = r2.recovery
    assert rec.chunks_damaged == 1 and rec.reason.startswith(
        f"damaged chunk at byte {c} (the message record at byte {at - 22 - 9 - c - 49} of the decompressed chunk at byte "
        f"{c} is damaged (ValueError: record length 1000000 runs past the end of the chunk's "), rec.reason
    got = [m.data for m in r2.messages(["/osl/measurement"])]
    assert good not in got and all(len(x) == len(good) for x in got), "a garbled message was yielded"
    assert got[-1] == last


def test_a_cut_message_in_a_bag_without_a_sample_period_is_skipped(tmp_path: Path) -> None:
    """Without plant_sim's nominal.T_s, sea_analyze infers the sample period from the first stamps:
    a message cut to 6 bytes there was a struct.error traceback (status 1). It is skipped and counted."""
    w = BagWriter(tmp_path / "b").open()
    try:
        cid = w.add_topic("/osl/measurement", "sensor_msgs/msg/JointState")
        for k in range(50):
            d = joint_state_bytes(k * DT, JOINTS, [0.0, 0.0], [0.0, 0.0])
            w.write(cid, d if k != 10 else d[:6], 10**9 + k * DT)
    finally:
        w.close()
    r = analyze(str(tmp_path / "b"), "--out", str(tmp_path / "an"), "--no-plots")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    assert s["sample_period_ns"] == DT and s["topics"]["/osl/measurement"]["undecodable"] == 1, s["topics"]
    assert "(11 of 50 on /osl/measurement), log time" in s["topics"]["/osl/measurement"]["undecodable_first"]
