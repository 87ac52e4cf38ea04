"""The topic contract: loads, is consistent, and round-trips messages exactly."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from sea_control.contract import ContractError, load_contract, sample_index, sample_stamp_ns

NODES = {"plant_sim", "state_estimator", "dob", "fsf_controller", "impedance_controller", "gait_trajectory", "recorder", "*"}


def test_every_topic_well_formed():
    c = load_contract()
    assert {"/clock", "/diagnostics", "/parameter_events"} <= set(c.topics)
    for t in c.topics.values():
        assert t.publisher in NODES, t.name
        assert set(t.subscribers) <= NODES, t.name
        assert t.name.startswith("/")
        for f in t.fields.values():
            assert f.unit and f.quantity, (t.name, f.name)
        if t.per_sample:
            assert "recorder" in t.subscribers, t.name
            assert t.type == "sensor_msgs/msg/JointState"
            assert len(t.symbols()) == len(set(t.symbols()))


def test_symbols_unique_per_model_and_every_subscriber_has_a_publisher():
    """Per model: the per-sample symbols are unique; every subscriber of a per-sample topic other than the
    recorder publishes a per-sample topic of that model (it is a node of the loop, not a dangling reader);
    and in each scenario config/run_*.yaml (sea_run.model, sea_run.nodes) the per-sample topics of its model
    are published exactly by its nodes other than the recorder, plant_sim among them."""
    import yaml

    c = load_contract()
    for model in ("osl_testbed", "rfsea_linkage"):
        syms = [s for t in c.for_model(model) if t.per_sample for s in t.symbols()]
        assert len(syms) == len(set(syms)), model
        per = [t for t in c.for_model(model) if t.per_sample]
        publishers = {t.publisher for t in per}
        assert "plant_sim" in publishers
        for t in per:
            assert set(t.subscribers) - {"recorder"} <= publishers, (model, t.name, t.subscribers, publishers)
    runs = sorted((Path(__file__).resolve().parents[1] / "config").glob("run_*.yaml"))
    seen = set()
    for f in runs:
        run = yaml.safe_load(f.read_text())["sea_run"]["ros__parameters"]
        seen.add(run["model"])
        publishers = {t.publisher for t in c.for_model(run["model"]) if t.per_sample}
        assert "recorder" in run["nodes"] and publishers == set(run["nodes"]) - {"recorder"}, (f.name, publishers, run["nodes"])
    assert seen == {"osl_testbed", "rfsea_linkage"}, [f.name for f in runs]


def test_pack_unpack_is_bit_exact():
    c = load_contract()
    t = c.topic("/rfsea/state_estimate")
    vals = {s: math.pi * (i + 1) / 7.0 for i, s in enumerate(t.symbols())}
    stamp = sample_stamp_ns(987654, 1e-3)
    msg = t.pack(vals, stamp)
    s2, v2 = t.unpack(msg)
    assert s2 == stamp and v2 == vals
    assert list(msg.name) == t.joints


def test_sample_index_roundtrip_and_off_grid():
    for T_s in (1 / 450, 1e-3):
        for k in (0, 1, 449, 10**7):
            assert sample_index(sample_stamp_ns(k, T_s), T_s) == k
    with pytest.raises(ValueError, match="not on the"):
        sample_index(sample_stamp_ns(5, 1 / 450) + 1, 1 / 450)


def test_bad_contract_names_topic(tmp_path: Path):
    p = tmp_path / "t.yaml"
    p.write_text("version: 1\nqos_profiles: {c: {reliability: reliable, history: keep_last, depth: 1, durability: volatile}}\n"
                 "topics:\n  - {name: /x, type: std_msgs/msg/Float64, qos: nope, publisher: dob, subscribers: [], models: [osl_testbed], fields: {}}\n")
    with pytest.raises(ContractError, match="topic /x: unknown qos profile 'nope'"):
        load_contract(p)


def test_fast_codec_matches_rclpy_serialization_both_ways():
    """sea_control.nodes.cdr (what the nodes publish) reads rclpy's bytes and rclpy reads its bytes."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from sea_control.nodes.sampling import codec

    c = load_contract()
    n = 0
    for t in c.topics.values():
        if not t.per_sample:
            continue
        cd = codec(t)
        vals = {s: (-1.0) ** i * math.e ** (i - 3) for i, s in enumerate(t.symbols())}
        stamp = sample_stamp_ns(123456, 1 / 450)
        ref = t.pack(vals, stamp)
        assert cd.decode(serialize_message(ref)) == (stamp, vals), t.name
        back = deserialize_message(cd.encode(vals, stamp), JointState)
        assert t.unpack(back) == (stamp, vals) and list(back.name) == t.joints, t.name
        n += 1
    assert n >= 10
    with pytest.raises(ValueError, match=r"JointState.name is \['knee_motor'\]: expected \['knee_motor', 'dob'\]"):
        codec(c.topic("/osl/motor_command")).decode(serialize_message(c.topic("/osl/voltage_desired").pack({"V_des": 1.0}, 0)))


def test_ros_nodes_doc_topic_table_is_the_generated_one():
    """docs/readme/ros_nodes.md's topic table is the contract's own markdown_table() (README audit)."""
    from pathlib import Path

    from sea_control.contract import load_contract

    doc = (Path(__file__).resolve().parents[1] / "docs" / "readme" / "ros_nodes.md").read_text()
    tab = load_contract().markdown_table().strip()
    assert tab in doc, "regenerate the table: see the command above it in docs/readme/ros_nodes.md"
