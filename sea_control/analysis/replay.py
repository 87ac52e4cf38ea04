"""``sea_replay BAG [--config PARAMS.yaml] [--set node.param=value ...] [--nodes a,b] --out NEWBAG``.

Feeds the recorded measurement topics of a bag back through the state
estimator (and optionally the impedance controller) with new parameters and
writes a new bag: every recorded message is copied byte for byte, except the
outputs of the replayed nodes, which are recomputed sample by sample.

The replayed node is the node itself, run headless: its class's own
``make_table``/``configure``/``compute`` (:mod:`sea_control.nodes.state_estimator`,
:mod:`sea_control.nodes.impedance_controller`) with ``setup_io`` captured
instead of creating ROS entities, so the replay has no algorithm of its own.
Its inputs for sample k are the recorded (or already replayed) messages
stamped k, exactly what the live node consumed in lockstep. This is an
open-loop replay: the plant does not react to the new estimates.

Parameters: recorded values of the node <- ``--config`` (a ROS 2 params file;
the node's section) <- ``--set node.param=value``, validated by the node's
table (a bad value exits 2 with the reason). With the recorded parameters
the replay of a lockstep bag reproduces the recorded outputs byte for byte
(tested in test/test_replay.py; the outputs are encoded by the node's own
codec). A real-time bag is refused unless ``--allow-realtime``: there the live
node fed a lagged input its latest value and dropped incomplete samples, so a
sample-by-sample replay computes something else (on a loaded host the RLS error
went from 5.7 % recorded to 79 % replayed). The new bag records the parameters
used and ``custom_data["sea_control.replay"]`` (source bag, nodes, changes); the
report counts the samples written and those not recomputed (an input missing).
"""
from __future__ import annotations

import argparse
import importlib
import json
import struct
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

from sea_control.bagio import BagError, BagReader, BagWriter
from sea_control.bagio.common import error_text
from sea_control.nodes.cdr import stamp_of
from sea_control.params import ParamError, did_you_mean, load_params_file, parse_set_args, writable_dir

NODES = {"state_estimator": ("sea_control.nodes.state_estimator", "StateEstimatorNode"),
         "impedance_controller": ("sea_control.nodes.impedance_controller", "ImpedanceNode")}
ORDER = ("state_estimator", "impedance_controller")


class Headless:
    """A SampleNode subclass's configure/compute without ROS (see module docstring)."""

    def __init__(self, name: str, recorded: Mapping[str, Any], overrides: Mapping[str, Any]) -> None:
        from sea_control.contract import load_contract
        from sea_control.nodes.base import COMMON_SPECS
        from sea_control.nodes.diag import Faults
        from sea_control.params import ParamTable

        mod, cls_name = NODES[name]
        cls = getattr(importlib.import_module(mod), cls_name)
        obj = cls.__new__(cls)
        obj.contract = load_contract()
        obj.faults = Faults()
        obj.mode = "lockstep"
        io: Dict[str, Any] = {}
        obj.setup_io = lambda inputs, outputs: io.update(inputs=inputs, outputs=outputs)
        own = obj.make_table()
        table = ParamTable(own.section, list(COMMON_SPECS) + list(own.specs), own.checks)
        base = {k: v for k, v in recorded.items() if k in table}
        unknown = [k for k in overrides if k not in table]
        if unknown:
            raise ParamError(f"{name}: unknown parameter(s) {', '.join(unknown)}" + did_you_mean(unknown[0], own.names())
                             + f": expected one of {name}'s table: {', '.join(own.names())}")
        # the live node's own settings (mode, executor, timing, watchdog): the replay has no clock or DDS, so a new
        # value would change nothing and yet be recorded as a change (the value the bag holds is harmless)
        inert = [k for k in overrides if k in {s.name for s in COMMON_SPECS} and overrides[k] != recorded.get(k)]
        if inert:
            raise ParamError(f"{name}.{inert[0]} has no effect in a replay: it sets the live node's {', '.join(inert)}, "
                             f"and the replay recomputes {name}'s outputs sample by sample without ROS; expected one of "
                             f"{name}'s own parameters")
        self.values = table.resolve(dict(overrides), base=base)
        obj.values = dict(self.values)
        obj.configure(dict(self.values))
        self.name, self.obj = name, obj
        self.inputs = io["inputs"]
        self.outputs = [obj.contract.topic(o) for o in io["outputs"]]
        self.in_topics = [obj.contract.topic(i.topic) for i in self.inputs]

    def run(self, cols: Mapping[str, Dict[int, Dict[str, float]]], ks: List[int]) -> Dict[str, Dict[int, Dict[str, float]]]:
        """Outputs per topic per sample for the trigger samples ``ks`` (inputs from ``cols``)."""
        out: Dict[str, Dict[int, Dict[str, float]]] = {t.name: {} for t in self.outputs}
        from sea_control.contract import dt_ns_of

        # the sample step [ns] from the node's own T_s (stamps are k * dt_ns): the first two stamps
        # gave twice the step when the bag missed sample 1, and every lagged input was then looked up wrong
        T_s = self.values.get("nominal.T_s")
        dt = dt_ns_of(float(T_s)) if T_s else (min(b - a for a, b in zip(ks, ks[1:])) if len(ks) > 1 else 1)
        for k in ks:
            x: Dict[str, float] = {}
            ok = True
            for inp, t in zip(self.inputs, self.in_topics):
                v = cols.get(t.name, {}).get(k - inp.lag * dt)
                if v is None:
                    if inp.lag and inp.initial:
                        v = dict(inp.initial)
                    else:
                        ok = False
                        break
                x.update(v)
            if not ok:
                continue
            y = self.obj.compute(k, x)
            for t in self.outputs:
                out[t.name][k] = {s: y[s] for s in t.symbols()}
        return out


def _columns(reader: BagReader, names: List[str]) -> Dict[str, Dict[int, Dict[str, float]]]:
    from sea_control.contract import load_contract
    from sea_control.nodes.cdr import read_joint_state

    c = load_contract()
    cols: Dict[str, Dict[int, Dict[str, float]]] = {n: {} for n in names}
    for m in reader.messages(names):
        try:
            stamp, _, joints, *arrs = read_joint_state(m.data)
        except (struct.error, ValueError, IndexError) as e:   # named by its place in the file (it was the topic only)
            raise reader.message_error(m, f"a message is not a valid sensor_msgs/msg/JointState ({error_text(e)})",
                                       "a little-endian CDR JointState, as the recorder stores it") from None
        t = c.topic(m.topic)
        if joints != t.joints:  # the arrays would be read swapped
            raise BagError(f"{m.topic} stamp {stamp}: JointState.name is {joints}: expected {t.joints}, in this order; "
                           f"{reader.where(m)}")
        by = dict(zip(("position", "velocity", "effort"), arrs))
        vals: Dict[str, float] = {}
        for f, spec in t.fields.items():
            if len(by[f]) != len(spec.symbols):
                raise BagError(f"{m.topic} stamp {stamp}: field {f} has {len(by[f])} values, expected {len(spec.symbols)}; "
                               f"{reader.where(m)}")
            vals.update(zip(spec.symbols, by[f]))
        cols[m.topic].setdefault(stamp, vals)  # a re-sent sample is kept once
    return cols


def _known_sections() -> set:
    """Every section name a sea_control params file may hold: the nodes and the experiments' tables."""
    from sea_control.run_config import NODE_MODULES
    from sea_control.experiments.cli import EXPERIMENTS, load_experiment

    out = set(NODE_MODULES)
    for name in EXPERIMENTS:
        out |= set(load_experiment(name).tables())
    return out


def replay(bag: str, out: str, nodes: List[str], config: Optional[str], sets: Mapping[str, Mapping[str, Any]],
           allow_realtime: bool = False) -> Dict[str, Any]:
    """Replay ``nodes`` over ``bag`` into the new bag ``out``; returns a short report."""
    from sea_control.nodes.sampling import codec

    reader = BagReader(bag)
    P = reader.parameters
    doc = load_params_file(config) if config else {}
    for s in sets:
        if s not in nodes:
            raise ParamError(f"--set {s}.*: {s} is not replayed: expected one of {', '.join(nodes)} "
                             f"(--nodes chooses what is replayed)")
    # a misspelt section would change nothing, silently; the other recorded nodes' sections (sea_run's
    # own params.yaml has them all) are not replayed and are left out
    known = (_known_sections() | set(P)) if doc else set()  # NODE_MODULES holds the replayed NODES too
    unknown = [s for s in doc if s not in ("**", "*") and s not in known]
    if unknown:
        hint = did_you_mean(unknown[0], list(NODES) + sorted(P))
        raise ParamError(f"--config {config}: section {unknown[0]!r} is not a sea_control node or experiment section{hint}: "
                         f"expected one of {', '.join(nodes)} (replayed) or /**; the bag's nodes: {', '.join(sorted(P))}")
    runners = []
    realtime = any(P.get(n, {}).get("mode") == "realtime" for n in nodes)
    for n in [x for x in ORDER if x in nodes]:
        if n not in P:
            raise BagError(f"the bag has no recorded parameters of {n}: cannot replay it (recorded: {', '.join(sorted(P))}); "
                           f"sea_replay re-runs the open-loop {' and '.join(ORDER)} of an rfsea_linkage bag, and the OSL "
                           f"dob / fsf_controller act in closed loop on the plant, so an OSL bag has nothing to replay")
        over = {**doc.get("**", {}), **doc.get(n, {})}
        over = {k: v for k, v in over.items() if k in doc.get(n, {}) or k.startswith("nominal.")}
        # ROS's own clock switch: sea_run writes it into every node section of its params.yaml; the
        # replay's time is the bag's sample index, so it has no meaning here and is not a table entry
        over.pop("use_sim_time", None)
        # removed in session 18 (the graph ignored it: state_estimator.estimator chooses); a params.yaml written
        # before then holds its default, which meant nothing either
        if over.get("mass_estimator.method") == "rls":
            del over["mass_estimator.method"]
        over.update(sets.get(n, {}))
        if P[n].get("mode") == "realtime" and not allow_realtime:
            raise BagError(f"the bag was recorded in real time ({n}.mode = realtime): the live {n} fed a lagged input "
                           "its latest value and dropped incomplete samples, so a sample-by-sample replay would not "
                           "reproduce it; replay a lockstep bag, or pass --allow-realtime to replay it anyway")
        runners.append(Headless(n, P[n], over))
    need = sorted({t.name for r in runners for t in r.in_topics})
    reader.require({t: "sensor_msgs/msg/JointState" for t in need if t not in {o.name for r in runners for o in r.outputs}},
                   "replay")
    absent = sorted({o.name for r in runners for o in r.outputs}
                    - {n for n, t in reader.topics.items() if t.count})
    if absent:
        raise BagError(f"the bag has no recorded {', '.join(absent)}: the replay replaces a node's recorded outputs "
                       "sample by sample, at their recorded times, so there is nothing to replace")
    cols = _columns(reader, need)
    trigger = runners[0].in_topics[0].name
    ks = sorted(cols[trigger])
    replayed: Dict[str, Dict[int, Dict[str, float]]] = {}
    for r in runners:
        res = r.run({**cols, **replayed}, ks)
        replayed.update(res)
        cols.update(res)
    # write: copy everything, replacing the replayed topics sample by sample
    topics = {t.name: t for r in runners for t in r.outputs}
    w = BagWriter(out).open()
    try:
        cids = {n: w.add_topic(n, t.msgtype, (t.qos or [{}])[0]) for n, t in reader.topics.items()}
        for n, t in topics.items():
            if n not in cids:
                cids[n] = w.add_topic(n, t.type, {"depth": 100})
        for node, vals in P.items():
            w.record_parameters(node, vals)
        for r in runners:
            w.record_parameters(r.name, r.values)
        w.custom_data["sea_control.replay"] = json.dumps({"source": str(bag), "nodes": [r.name for r in runners],
                                                          "changes": {r.name: {k: v for k, v in r.values.items()
                                                                               if P[r.name].get(k) != v} for r in runners}},
                                                         default=str)
        written: Dict[str, set] = {n: set() for n in topics}
        duplicates: Dict[str, int] = {n: 0 for n in topics}
        codecs = {n: codec(t) for n, t in topics.items()}
        for m in reader.messages():
            if m.topic in topics:
                try:
                    k = stamp_of(m.data)
                except struct.error:
                    raise reader.message_error(m, f"a message of {len(m.data)} bytes has no header.stamp",
                                               "a message that starts with a std_msgs/Header") from None
                if k in written[m.topic]:   # a lockstep resend of sample k (a loaded host): one copy is kept
                    duplicates[m.topic] += 1
                    continue
                if k not in replayed[m.topic]:
                    continue
                written[m.topic].add(k)
                data = codecs[m.topic].encode(replayed[m.topic][k], k)
                w.write(cids[m.topic], data, m.log_time_ns, m.publish_time_ns, len(written[m.topic]))
            else:
                w.write(cids[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    finally:
        w.close()
    return {"bag": out, "nodes": [r.name for r in runners], "samples": len(ks),
            "samples_written": {n: len(v) for n, v in written.items()},
            "samples_not_recomputed": {n: len(set(ks) - set(replayed[n])) for n in topics},
            # recorded outputs of samples not recomputed (or repeated stamps) are not copied: every output
            # in the new bag comes from the replayed parameters
            "recorded_outputs_dropped": {n: reader.topics[n].count - len(written[n]) - duplicates[n] for n in topics},
            # a lockstep resend (the plant re-sent y_k after lockstep.resend_s, the node its cached output):
            # the same sample twice in the recording, once in the replay
            "recorded_duplicates_dropped": duplicates,
            "mode": "realtime (--allow-realtime: not a reproduction)" if realtime else "lockstep",
            "changes": json.loads(w.custom_data["sea_control.replay"])["changes"],
            "source_recovery": reader.recovery.describe()}


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="sea_replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("--config", default=None, help="ROS 2 params file with new values (node sections)")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="node.param=value")
    ap.add_argument("--nodes", default="state_estimator", help=f"comma-separated, of: {', '.join(NODES)}")
    ap.add_argument("--out", required=True, help="new bag directory")
    ap.add_argument("--allow-realtime", action="store_true",
                    help="replay a bag recorded in real time (its outputs are then not reproduced)")
    args = ap.parse_args(argv)
    nodes = [n.strip() for n in args.nodes.split(",") if n.strip()]
    bad = [n for n in nodes if n not in NODES]
    if bad or not nodes:
        what = f"cannot replay {', '.join(bad)}" if bad else "--nodes is empty"
        print(f"sea_replay: error: {what}: expected {', '.join(NODES)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    err = writable_dir(out)
    if err:
        print(f"sea_replay: error: --out {out}: {err}", file=sys.stderr)
        return 2
    if out.exists():  # checked before the replay is computed (BagWriter.open would refuse it after)
        print(f"sea_replay: error: --out {out} exists already: expected a new bag directory (not overwriting)", file=sys.stderr)
        return 2
    try:
        rep = replay(args.bag, args.out, nodes, args.config, parse_set_args(args.sets), args.allow_realtime)
    except (BagError, ParamError, FileNotFoundError) as e:
        print(f"sea_replay: error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(rep, indent=1, default=str))
    for topic, n in rep["recorded_outputs_dropped"].items():
        if n:
            print(f"sea_replay: warning: {n} recorded {topic} messages are not in the new bag: their samples were not "
                  f"recomputed ({rep['samples_not_recomputed'][topic]} samples had an input missing)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
