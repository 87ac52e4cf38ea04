"""sea_control.bagio: rosbag2/MCAP writer and recovering reader, on real rclpy-serialised messages."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import joint_state_bytes  # noqa: E402

from sea_control.bagio import BagError, BagReader, BagWriter  # noqa: E402

DT = 2_222_222  # ns, 450 Hz


NO_TIMED_FLUSH_S = 3600.0  # chunks closed by size only (no timed flush)


def _write(path: Path, n: int = 3000, chunk_size: int = 16 * 1024, close: bool = True,
           flush_period_s: float = 0.025) -> BagWriter:
    w = BagWriter(path, chunk_size=chunk_size, flush_period_s=flush_period_s).open()
    a = w.add_topic("/osl/measurement", "sensor_msgs/msg/JointState", {"depth": 100})
    b = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", {"reliability": "best_effort", "depth": 1})
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    w.record_parameters("plant_sim", {"T_s": 1 / 450, "model": "osl_testbed"})
    w.written = []
    for k in range(n):
        data = joint_state_bytes(k * DT, ["knee_motor", "environment_motor"], [0.1 * k, -0.2 * k])
        w.written.append(data)
        w.write(a, data, 10**9 + k * DT, 10**9 + k * DT - 1000, sequence=k + 1)
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(k * DT, 10**9)
        w.write(b, serialize_message(c), 10**9 + k * DT, sequence=k + 1)
    if close:
        w.close()
    return w


def test_round_trip_bytes_types_qos_params_and_rosbags_compat(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    w = _write(bag, n=500)
    r = BagReader(bag)
    assert r.recovery.complete, r.recovery.describe()
    assert r.topics["/osl/measurement"].msgtype == "sensor_msgs/msg/JointState"
    assert r.topics["/osl/measurement"].count == 500 and r.topics["/clock"].count == 500
    assert r.topics["/clock"].qos[0]["reliability"] == "best_effort"
    assert r.parameters["plant_sim"]["model"] == "osl_testbed"
    msgs = [m for m in r.messages(["/osl/measurement"])]
    assert [m.sequence for m in msgs] == list(range(1, 501))
    assert all(m.data == d for m, d in zip(msgs, w.written))  # byte for byte (padding included)
    assert msgs[7].publish_time_ns == msgs[7].log_time_ns - 1000
    # bare .mcap works too
    assert BagReader(bag / "bag.mcap").topics["/clock"].count == 500
    # rosbags (an independent reader) reads the same bag, metadata.yaml v9 included
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as rb:
        assert rb.message_count == 1000
        conn = [c for c in rb.connections if c.topic == "/osl/measurement"][0]
        raw = next(rb.messages([conn]))[2]
        # rclpy's serialize_message pads JointState with trailing bytes that rosbags'
        # strict deserialize_cdr rejects; its per-type decoder reads the message itself.
        md = ts.get_msgdef(conn.msgtype)
        m, _ = md.deserialize_cdr_le(raw[4:], 0, md.cls, ts)
        assert list(m.name) == ["knee_motor", "environment_motor"]
    import yaml
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert "plant_sim" in meta["custom_data"]["sea_control.parameters"]


def test_close_in_finally_keeps_bag_after_exception(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    w = BagWriter(bag).open()
    cid = w.add_topic("/x", "std_msgs/msg/Float64")
    with pytest.raises(RuntimeError):
        try:
            for k in range(100):
                w.write(cid, b"\x00\x01\x00\x00" + bytes(8), k)
            raise RuntimeError("boom")
        finally:
            w.close()
    r = BagReader(bag)
    assert r.recovery.complete and r.topics["/x"].count == 100


def test_flushed_data_is_on_disk_while_open(tmp_path: Path) -> None:
    """What a SIGKILL would leave: the file as it is on disk before close()."""
    bag = tmp_path / "bag"
    w = _write(bag, n=1000, close=False)
    w.flush()
    snap = tmp_path / "snap"
    shutil.copytree(bag, snap)
    w.close()
    r = BagReader(snap)
    assert not r.recovery.complete
    assert r.topics["/osl/measurement"].count == 1000  # everything up to the flush
    assert "TRUNCATED" in r.recovery.describe()


@pytest.mark.parametrize("frac", [0.3, 0.77, 0.999])
def test_truncated_file_recovers_complete_chunks(tmp_path: Path, frac: float) -> None:
    bag = tmp_path / "bag"
    _write(bag, n=3000)
    f = bag / "bag.mcap"
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * frac)])
    r = BagReader(bag)
    rec = r.recovery
    assert not rec.complete and rec.bytes_lost > 0 and rec.chunks_read >= 1
    n = r.topics["/osl/measurement"].count
    assert 0 < n < 3000 if frac < 0.99 else 0 < n <= 3000
    seqs = [m.sequence for m in r.messages(["/osl/measurement"])]
    assert seqs == list(range(1, n + 1))  # a clean prefix: nothing garbled, nothing skipped
    assert rec.metadata_counts["/osl/measurement"] == 3000  # what metadata.yaml claims


def test_damaged_chunk_stops_at_damage(tmp_path: Path) -> None:
    """A damaged record frame (the middle chunk's length field overwritten, 0xff bytes: implausible):
    the rest of the file cannot be framed, so reading stops there. Exactly the messages of the chunks
    before it are read (byte for byte the first ones written; their number from the previous chunk's
    message_end_time, not from the reader), the bytes read end with that chunk, and the reason names
    the frame, not a damaged chunk body or the end of the file.

    The chunks are closed by size only (no timed flush): with the writer's 25 ms flush the chunk layout
    depended on the host, and zeroed bytes at mid-file hit a chunk body in some runs, a frame or the
    end of the file in others (session 17 review), each passing the loose checks this test had."""
    bag = tmp_path / "bag"
    w = _write(bag, n=3000, chunk_size=16 * 1024, flush_period_s=NO_TIMED_FLUSH_S)
    f = bag / "bag.mcap"
    data = bytearray(f.read_bytes())
    pos, chunks = 8, []   # the chunk records (op 0x06): (offset, end of the record, message_end_time)
    while pos + 9 <= len(data):
        op, ln = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if op == 0x06:
            chunks.append((pos, pos + 9 + ln, int.from_bytes(data[pos + 17:pos + 25], "little")))
        if op == 0x02 or ln > len(data):
            break
        pos += 9 + ln
    j = len(chunks) // 2
    assert j >= 2, f"{len(chunks)} chunks"
    p0 = chunks[j][0]
    expect = (chunks[j - 1][2] - 10**9) // DT + 1   # /osl/measurement k = 0 .. expect-1 are in the chunks before
    assert 0 < expect < 3000
    data[p0 + 1:p0 + 9] = b"\xff" * 8
    f.write_bytes(bytes(data))
    r = BagReader(bag)
    rec = r.recovery
    assert not rec.complete and rec.reason.startswith("damaged record (ValueError: record length") \
        and "is implausible" in rec.reason, rec.reason
    assert rec.chunks_read == j and rec.chunks_damaged == 0 and rec.bytes_read == chunks[j - 1][1], rec.as_dict()
    assert r.topics["/osl/measurement"].count == expect
    assert [m.data for m in r.messages(["/osl/measurement"])] == w.written[:expect]


def test_damaged_chunk_body_is_skipped_and_the_rest_read(tmp_path: Path) -> None:
    """1 KiB overwritten inside one chunk's body (its frame intact): only that chunk is lost
    (bad-input review, session 5: everything after it used to be dropped).

    The chunks are closed by size only (no timed flush): with the writer's 25 ms flush a slow
    host closed chunks of under 2 KiB, and the 1 KiB then ran past the chunk into the next
    record's frame (session 13 CI), which is another test's case (a damaged frame ends the read)."""
    bag = tmp_path / "bag"
    _write(bag, n=3000, chunk_size=16 * 1024, flush_period_s=NO_TIMED_FLUSH_S)
    f = bag / "bag.mcap"
    ok = BagReader(bag)
    n_chunks = ok.recovery.chunks_read
    last = [m.data for m in ok.messages(["/osl/measurement"])][-1]
    data = bytearray(f.read_bytes())
    # find the chunk records (op 0x06) and damage the middle one's body, not its 9-byte header
    pos, chunks = 8, []
    while pos + 9 <= len(data):
        op, ln = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        if op == 0x06:
            chunks.append((pos, ln))
        if op == 0x02 or ln > len(data):
            break
        pos += 9 + ln
    p0, ln = chunks[len(chunks) // 2]
    assert ln // 2 + 1024 < ln, f"chunk of {ln} bytes: the damage would reach past its body"
    data[p0 + 9 + ln // 2: p0 + 9 + ln // 2 + 1024] = b"\xa5" * 1024
    f.write_bytes(bytes(data))
    r = BagReader(bag)
    rec = r.recovery
    assert not rec.complete and rec.chunks_damaged == 1 and rec.chunks_read == n_chunks - 1
    lost = 3000 - r.topics["/osl/measurement"].count
    assert 0 < lost < 3000 // n_chunks * 3  # one chunk's worth (two topics share a chunk), not half the file
    assert "damaged chunk" in rec.describe() and rec.bytes_lost >= 1024
    got = [m.data for m in r.messages(["/osl/measurement"])]
    assert got[-1] == last  # the messages after the damage are there


def test_not_a_bag_and_foreign_errors(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="does not exist"):
        BagReader(tmp_path / "nope")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(BagError, match="not a bag"):
        BagReader(tmp_path / "x.txt")
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap at all" * 10)
    with pytest.raises(BagError, match="not a readable MCAP"):
        BagReader(tmp_path / "junk.mcap")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no .mcap"):
        BagReader(tmp_path / "empty")


def test_require_names_missing_and_wrong_types(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    _write(bag, n=10)
    r = BagReader(bag)
    r.require({"/osl/measurement": "sensor_msgs/msg/JointState"})
    with pytest.raises(BagError) as e:
        r.require({"/osl/motor_command": "sensor_msgs/msg/JointState", "/clock": "std_msgs/msg/Float64"})
    msg = str(e.value)
    assert "missing topics: /osl/motor_command" in msg
    assert "/clock is rosgraph_msgs/msg/Clock, expected std_msgs/msg/Float64" in msg


def test_writer_refuses_existing_dir_and_unknown_type(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagWriter(tmp_path / "bag").open()
    w = BagWriter(tmp_path / "b2").open()
    try:
        with pytest.raises(BagError, match="unknown"):
            w.add_topic("/y", "nonexistent_msgs/msg/Foo")
    finally:
        w.close()


def test_messages_whose_channel_was_in_a_damaged_chunk_are_counted_lost(tmp_path: Path) -> None:
    """The channel records sit in the first chunk: if it is damaged, later messages cannot be
    attributed to a topic. They are counted lost, not yielded with an empty topic (review, session 5)."""
    bag = tmp_path / "bag"
    _write(bag, n=3000, chunk_size=16 * 1024, flush_period_s=NO_TIMED_FLUSH_S)  # chunk sizes not host-dependent
    f = bag / "bag.mcap"
    data = bytearray(f.read_bytes())
    pos = 8
    while data[pos] != 0x06:  # the first chunk record
        pos += 9 + int.from_bytes(data[pos + 1:pos + 9], "little")
    ln = int.from_bytes(data[pos + 1:pos + 9], "little")
    assert ln // 2 + 256 < ln, f"chunk of {ln} bytes: the damage would reach past its body"
    data[pos + 9 + ln // 2: pos + 9 + ln // 2 + 256] = b"\xa5" * 256
    f.write_bytes(bytes(data))
    r = BagReader(bag)
    assert r.recovery.chunks_damaged == 1
    msgs = list(r.messages())
    assert msgs and all(m.topic for m in msgs)
    # the summary at the end repeats the channel records: the later messages are attributed after all
    assert r.topics["/osl/measurement"].count > 2500 and r.recovery.messages_unknown_channel == 0
    # without the summary (a recorder killed before it), they cannot be attributed: counted lost
    data2 = bytearray(f.read_bytes())
    f.write_bytes(bytes(data2[: int(len(data2) * 0.8)]))
    r2 = BagReader(bag)
    assert r2.recovery.messages_unknown_channel > 0 and "channel definitions" in r2.recovery.describe()
    assert all(m.topic for m in r2.messages())


def test_parameters_of_any_ros_type_survive_close(tmp_path: Path) -> None:
    """The recorder snapshots every node in the domain, a byte-array parameter included: close() raised
    a TypeError on it (no footer, no recorded parameters, a traceback). Now it never raises, and the
    recorder stores a ROS byte array as its values 0-255."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    from sea_control.nodes.recorder import _py

    w = BagWriter(tmp_path / "b").open()
    w.record_parameters("third_party", {"blob": [b"\x01", b"\x02"], "raw": b"\xff"})
    w.close()
    r = BagReader(tmp_path / "b")
    assert r.recovery.complete, r.recovery.describe()
    assert "third_party" in r.parameters, r.parameters
    v = ParameterValue(type=ParameterType.PARAMETER_BYTE_ARRAY, byte_array_value=[b"\x01", b"\xfe"])
    assert _py(v) == [1, 254]
    assert _py(ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.5])) == [0.5]


@pytest.mark.parametrize("content, why", [
    ("\x00" * 64, "is not valid YAML"),                       # what a power loss mid-rewrite can leave
    ("- a\n- b\n", "no rosbag2_bagfile_information mapping"),
    ("rosbag2_bagfile_information: foo\n", "no rosbag2_bagfile_information mapping"),
    ("rosbag2_bagfile_information:\n  topics_with_message_count:\n  - message_count: 3\n", "without topic_metadata.name"),
    (None, "cannot be read"),                                  # a directory named metadata.yaml
])
def test_an_unusable_metadata_yaml_is_ignored_with_the_reason(tmp_path: Path, content, why) -> None:
    """The reader needs only the MCAP file: a damaged metadata.yaml gave AttributeError / KeyError /
    IsADirectoryError tracebacks or refused an intact bag; now it is ignored and the reason kept."""
    bag = tmp_path / "b"
    _write(bag, n=50)
    meta = bag / "metadata.yaml"
    meta.unlink()
    if content is None:
        meta.mkdir()
    else:
        meta.write_text(content)
    r = BagReader(bag)
    assert r.recovery.complete and r.topics["/clock"].count == 50, r.recovery.describe()
    assert why in r.recovery.metadata_problem and r.recovery.as_dict()["metadata_yaml_problem"], r.recovery.metadata_problem


def test_a_renamed_mcap_file_is_found(tmp_path: Path) -> None:
    """metadata.yaml names b.mcap, the directory holds only renamed.mcap: it is read (the error said
    'holds no .mcap file'), and the mismatch is noted."""
    bag = tmp_path / "b"
    _write(bag, n=20)
    next(bag.glob("*.mcap")).rename(bag / "renamed.mcap")
    r = BagReader(bag)
    assert r.topics["/clock"].count == 20 and "not found: read renamed.mcap" in r.recovery.metadata_problem


def test_an_unchunked_mcap_file_is_read_like_a_chunked_one(tmp_path: Path) -> None:
    """Messages outside chunks are valid MCAP (mcap's Writer(use_chunking=False), rosbag2's no-chunking
    option); they were skipped, so such a bag read as empty ("missing topics" while listing them)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    src = tmp_path / "b"
    _write(src, n=200)
    flat = tmp_path / "flat.mcap"
    with open(next(src.glob("*.mcap")), "rb") as f, open(flat, "wb") as g:
        r, w = make_reader(f), Writer(g, use_chunking=False)
        w.start(profile="ros2", library="test")
        sm, cm = {}, {}
        for sch, ch, msg in r.iter_messages():
            if sch.id not in sm:
                sm[sch.id] = w.register_schema(sch.name, sch.encoding, sch.data)
            if ch.id not in cm:
                cm[ch.id] = w.register_channel(ch.topic, ch.message_encoding, sm[sch.id], ch.metadata)
            w.add_message(cm[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()
    a, b = BagReader(src), BagReader(flat)
    assert b.recovery.complete and b.recovery.chunks_read == 0, b.recovery.describe()
    assert {n: t.count for n, t in b.topics.items()} == {n: t.count for n, t in a.topics.items()} == {
        "/osl/measurement": 200, "/clock": 200}
    assert list(b.messages()) == list(a.messages())
