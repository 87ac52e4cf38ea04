"""The topic contract (``msg_configs/topics.yaml``): every topic declared once.

The data part (:func:`load_contract`, :class:`Contract`, :class:`Topic`,
:func:`sample_index`, :func:`sample_stamp_ns`) has no rclpy import, so the
analysis tools can read bags against it without ROS. The ROS helpers
(:func:`qos_profile`, :func:`msg_class`, :meth:`Topic.pack`,
:meth:`Topic.unpack`) import rclpy / the message packages lazily.

Per-sample topics are ``sensor_msgs/msg/JointState`` messages used as a
stamped vector of float64 signals: ``header.stamp`` is the sample time
``t_k = k dt_ns`` (integer nanoseconds, ``dt_ns = round(T_s 1e9)``), so the
sequence number is ``k = stamp_ns // dt_ns`` (:func:`sample_index`); ``name``
holds the topic's ``joints`` and each listed field holds the topic's symbols in
that order. See the header of ``topics.yaml`` for the full convention.

Examples
--------
>>> c = load_contract()
>>> t = c.topic("/osl/measurement")
>>> t.type, t.publisher, t.fields["position"].symbols
('sensor_msgs/msg/JointState', 'plant_sim', ['phi_a', 'phi_j'])
>>> sorted(s for s in t.symbols())
['phi_a', 'phi_a_dot', 'phi_j', 'phi_j_dot']
>>> sample_index(sample_stamp_ns(12345, 1 / 450), 1 / 450)
12345
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import yaml

MODELS = ("osl_testbed", "rfsea_linkage")
_QOS_KEYS = {"reliability", "history", "depth", "durability"}
_JS_FIELDS = ("position", "velocity", "effort")


class ContractError(ValueError):
    """The contract file is malformed; the message names the topic and key."""


@dataclass(frozen=True)
class Field:
    """One message field used by a topic.

    Attributes
    ----------
    name : str
        Message field (``position``, ``velocity``, ``effort``, ``status`` ...).
    quantity : str
        What it carries (paper symbols and equation numbers).
    unit : str
        SI unit(s); a comma-separated list aligns with ``symbols``.
    symbols : list of str
        For per-sample JointState topics: the signal in each element.
    """

    name: str
    quantity: str
    unit: str
    symbols: List[str] = field(default_factory=list)

    def units(self) -> List[str]:
        """Unit of each symbol (one unit repeated, or the comma-separated list)."""
        u = [s.strip() for s in self.unit.split(",")]
        if len(u) == 1:
            return u * max(1, len(self.symbols))
        return u


@dataclass(frozen=True)
class Topic:
    """One contract topic."""

    name: str
    type: str
    qos: str
    qos_realtime: str
    publisher: str
    subscribers: List[str]
    models: List[str]
    per_sample: bool
    joints: List[str]
    fields: Dict[str, Field]

    def symbols(self) -> List[str]:
        """Every signal symbol the topic carries (per-sample topics)."""
        return [s for f in self.fields.values() for s in f.symbols]

    def unit_of(self, symbol: str) -> str:
        for f in self.fields.values():
            if symbol in f.symbols:
                return f.units()[f.symbols.index(symbol)]
        raise KeyError(f"{self.name} carries no symbol {symbol!r}: expected one of {', '.join(self.symbols())}")

    def qos_name(self, mode: str = "lockstep") -> str:
        return self.qos_realtime if mode == "realtime" else self.qos

    # ---- ROS side (lazy imports) --------------------------------------------
    def pack(self, values: Mapping[str, float], stamp_ns: int) -> Any:
        """A JointState for this per-sample topic from ``{symbol: value}``.

        Every symbol of the topic must be present; values are float64 as given.
        """
        from sensor_msgs.msg import JointState

        msg = JointState()
        msg.header.stamp.sec = int(stamp_ns // 1_000_000_000)
        msg.header.stamp.nanosec = int(stamp_ns % 1_000_000_000)
        msg.name = list(self.joints)
        for fname, f in self.fields.items():
            try:
                setattr(msg, fname, [float(values[s]) for s in f.symbols])
            except KeyError as e:
                raise KeyError(f"{self.name}: no value for symbol {e.args[0]!r} (field {fname})") from None
        return msg

    def unpack(self, msg: Any) -> Tuple[int, Dict[str, float]]:
        """``(stamp_ns, {symbol: value})`` from a JointState of this topic.

        Raises ValueError naming the field when an array has the wrong length, and when ``name``
        is not the contract's ``joints`` in their order (the arrays would be read swapped).
        """
        if list(msg.name) != self.joints:
            raise ValueError(f"{self.name}: JointState.name is {list(msg.name)}: expected {self.joints}, in this order")
        stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        out: Dict[str, float] = {}
        for fname, f in self.fields.items():
            arr = getattr(msg, fname)
            if len(arr) != len(f.symbols):
                raise ValueError(
                    f"{self.name}: field {fname} has {len(arr)} elements, expected {len(f.symbols)} ({', '.join(f.symbols)})"
                )
            for s, v in zip(f.symbols, arr):
                out[s] = float(v)
        return stamp_ns, out


@dataclass(frozen=True)
class Contract:
    """The whole contract: QoS profiles and topics."""

    version: int
    qos_profiles: Dict[str, Dict[str, Any]]
    topics: Dict[str, Topic]
    path: Optional[Path] = None

    def topic(self, name: str) -> Topic:
        try:
            return self.topics[name]
        except KeyError:
            raise KeyError(f"topic {name!r} is not in the contract {self.path}: expected one of {', '.join(self.topics)}") from None

    def for_model(self, model: str) -> List[Topic]:
        """Topics used when the plant is ``model``."""
        return [t for t in self.topics.values() if model in t.models]

    def published_by(self, node: str, model: str) -> List[Topic]:
        """Topics ``node`` publishes (``*`` topics excluded) for ``model``."""
        return [t for t in self.for_model(model) if t.publisher == node]

    def subscribed_by(self, node: str, model: str) -> List[Topic]:
        return [t for t in self.for_model(model) if node in t.subscribers]

    def topic_of_symbol(self, symbol: str, model: str) -> Topic:
        for t in self.for_model(model):
            if symbol in t.symbols():
                return t
        raise KeyError(f"no {model} topic carries symbol {symbol!r}")

    def markdown_table(self) -> str:
        """The topics as a Markdown table (for docs/readme/ros_nodes.md)."""
        rows = ["| topic | type | QoS (lockstep / real-time) | publisher | subscribers | models | field: symbols [unit] |",
                "|---|---|---|---|---|---|---|"]
        for t in self.topics.values():
            fs = "; ".join(
                f"{f.name}: {', '.join(f'{s} [{u}]' for s, u in zip(f.symbols, f.units()))}" if f.symbols else f"{f.name} [{f.unit}]"
                for f in t.fields.values()
            )
            rows.append(
                f"| `{t.name}` | `{t.type}` | {t.qos} / {t.qos_realtime} | {t.publisher} | {', '.join(t.subscribers)} | {', '.join(t.models)} | {fs} |"
            )
        return "\n".join(rows)


def _req(d: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in d:
        raise ContractError(f"{where}: missing key '{key}'")
    return d[key]


def load_contract(path: Optional[Union[str, Path]] = None) -> Contract:
    """Read and check ``msg_configs/topics.yaml`` (or ``path``).

    Raises
    ------
    ContractError
        Naming the topic and key that is missing or inconsistent.
    """
    if path is None:
        from sea_control.share import msg_config_path

        path = msg_config_path("topics.yaml")
    path = Path(path)
    doc = yaml.safe_load(path.read_text())
    where = str(path)
    profiles = _req(doc, "qos_profiles", where)
    for pname, p in profiles.items():
        if set(p) != _QOS_KEYS:
            raise ContractError(f"{where}: qos profile {pname}: expected keys {sorted(_QOS_KEYS)}, got {sorted(p)}")
    topics: Dict[str, Topic] = {}
    for i, t in enumerate(_req(doc, "topics", where)):
        tw = f"{where}: topics[{i}]"
        name = _req(t, "name", tw)
        tw = f"{where}: topic {name}"
        if name in topics:
            raise ContractError(f"{tw}: declared twice")
        qos = _req(t, "qos", tw)
        qos_rt = t.get("qos_realtime", qos)
        for q in (qos, qos_rt):
            if q not in profiles:
                raise ContractError(f"{tw}: unknown qos profile {q!r}: expected one of {', '.join(profiles)}")
        models = list(_req(t, "models", tw))
        for m in models:
            if m not in MODELS:
                raise ContractError(f"{tw}: unknown model {m!r}: expected one of {', '.join(MODELS)}")
        per_sample = bool(t.get("per_sample", False))
        joints = list(t.get("joints", []))
        fields: Dict[str, Field] = {}
        for fname, f in _req(t, "fields", tw).items():
            syms = list(f.get("symbols", []))
            fl = Field(fname, str(_req(f, "quantity", f"{tw}.{fname}")), str(_req(f, "unit", f"{tw}.{fname}")), syms)
            if per_sample:
                if fname not in _JS_FIELDS:
                    raise ContractError(f"{tw}: per-sample field {fname!r}: expected one of {', '.join(_JS_FIELDS)}")
                if len(syms) != len(joints):
                    raise ContractError(f"{tw}.{fname}: {len(syms)} symbols for {len(joints)} joints (JointState arrays match name)")
                if len(fl.units()) != len(syms):
                    raise ContractError(f"{tw}.{fname}: {len(fl.units())} units for {len(syms)} symbols")
            fields[fname] = fl
        if per_sample and _req(t, "type", tw) != "sensor_msgs/msg/JointState":
            raise ContractError(f"{tw}: per-sample topics must be sensor_msgs/msg/JointState")
        topics[name] = Topic(
            name=name,
            type=_req(t, "type", tw),
            qos=qos,
            qos_realtime=qos_rt,
            publisher=str(_req(t, "publisher", tw)),
            subscribers=list(_req(t, "subscribers", tw)),
            models=models,
            per_sample=per_sample,
            joints=joints,
            fields=fields,
        )
    return Contract(int(_req(doc, "version", where)), dict(profiles), topics, path)


# ---- sample time <-> sequence number ------------------------------------------
def dt_ns_of(T_s: float) -> int:
    """Integer sim-clock step [ns] for the sample time ``T_s`` [s]."""
    return int(round(T_s * 1e9))


def sample_stamp_ns(k: int, T_s: float) -> int:
    """Stamp [ns] of sample ``k``: ``k * round(T_s 1e9)``."""
    return int(k) * dt_ns_of(T_s)


def sample_index(stamp_ns: int, T_s: float) -> int:
    """Sequence number ``k`` of a per-sample message stamped ``stamp_ns``.

    Raises ValueError if the stamp is not on the sample grid.
    """
    dt = dt_ns_of(T_s)
    k, r = divmod(int(stamp_ns), dt)
    if r:
        raise ValueError(f"stamp {stamp_ns} ns is not on the {dt} ns sample grid (remainder {r} ns)")
    return k


# ---- ROS helpers (lazy) --------------------------------------------------------
def qos_profile(topic: Union[str, Topic], mode: str = "lockstep", contract: Optional[Contract] = None) -> Any:
    """rclpy ``QoSProfile`` of a topic in ``mode`` (``lockstep`` or ``realtime``)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    c = contract or load_contract()
    t = topic if isinstance(topic, Topic) else c.topic(topic)
    p = c.qos_profiles[t.qos_name(mode)]
    return QoSProfile(
        reliability={"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}[p["reliability"]],
        history={"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}[p["history"]],
        depth=int(p["depth"]),
        durability={"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}[p["durability"]],
    )


def msg_class(type_name: str) -> Any:
    """The Python message class of ``pkg/msg/Name``."""
    import importlib

    try:
        pkg, kind, name = type_name.split("/")
    except ValueError:
        raise ValueError(f"message type {type_name!r}: expected pkg/msg/Name") from None
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def all_symbols(model: str, contract: Optional[Contract] = None) -> Sequence[str]:
    """Every per-sample symbol of ``model``'s graph, in contract order."""
    c = contract or load_contract()
    return [s for t in c.for_model(model) if t.per_sample for s in t.symbols()]


def read_signals(bag: Union[str, Path], topic_names: Sequence[str], contract: Optional[Contract] = None) -> Dict[str, Dict[str, Any]]:
    """Per-sample signals of a recorded bag: ``{topic: {"stamp_ns": [...], symbol: [...]}}``.

    Messages are taken in file order and deserialised with rclpy; duplicate
    stamps (a lockstep re-send) are kept once. Needs rclpy and sea_control.bagio.
    """
    from rclpy.serialization import deserialize_message

    from sea_control.bagio import BagReader

    c = contract or load_contract()
    topics = {n: c.topic(n) for n in topic_names}
    cls = {n: msg_class(t.type) for n, t in topics.items()}
    out: Dict[str, Dict[str, Any]] = {n: {"stamp_ns": [], **{s: [] for s in t.symbols()}} for n, t in topics.items()}
    seen: Dict[str, set] = {n: set() for n in topics}
    for m in BagReader(bag).messages(list(topics)):
        stamp, vals = topics[m.topic].unpack(deserialize_message(m.data, cls[m.topic]))
        if stamp in seen[m.topic]:
            continue
        seen[m.topic].add(stamp)
        out[m.topic]["stamp_ns"].append(stamp)
        for s, v in vals.items():
            out[m.topic][s].append(v)
    return out
