"""The driver seam of ``plant_sim``: a user's plant adapter (hardware) loaded by import path, and checked.

``plant_sim``'s read-only parameter ``adapter`` (:data:`ADAPTER_SPEC`) is ``""`` (the model's built-in
simulated plant, :data:`sea_control.nodes.plants.ADAPTERS`) or ``package.module:ClassName``, a class
with the interface :class:`PlantAdapter` describes. The node's topics and their symbols stay the
model's (the contract's); the adapter's own :meth:`PlantAdapter.table` replaces the simulated plant's
parameters in the ``plant_sim`` section. Every check here raises :class:`~sea_control.params.ParamError`
with one line saying what, where and what was expected: at resolve time (``sea_run``,
:func:`adapter_for` on the offline table) the import, the class and its table; at node start
(:func:`make_adapter`) also ``T_s``, ``saturated`` and the keys of the first ``measure()``. No rclpy import.
"""
from __future__ import annotations

import importlib
import inspect
import math
from typing import Any, Callable, Dict, List, Mapping, Optional, Protocol, Sequence, Tuple, runtime_checkable

from sea_control.nodes.plants import ADAPTERS
from sea_control.params import ParamError, ParamSpec, ParamTable

ADAPTER_SPEC = ParamSpec("adapter", "", "plant adapter: '' = the model's simulated plant, or an import path "
                         "package.module:ClassName of a user's class (hardware) with the interface of "
                         "sea_control.nodes.adapters.PlantAdapter (docs/readme/ros_nodes.md)", "", read_only=True)

#: Members every adapter class must have (methods); ``T_s`` and ``saturated`` are checked on the instance
CLASS_MEMBERS = ("table", "measure", "step", "safe_command", "set_params")
INSTANCE_MEMBERS = ("T_s", "saturated")


@runtime_checkable
class PlantAdapter(Protocol):
    """The interface of a ``plant_sim`` adapter: the hardware author's reference.

    ``plant_sim -p adapter:=my_pkg.my_module:MyKnee`` (or ``sea_run ... --set plant_sim.adapter=...``)
    imports ``MyKnee`` at start and drives it in place of the simulated plant; topics, message
    layouts and symbols are the ``model``'s (``msg_configs/topics.yaml``). All angles are in the
    motor frame as the contract defines them: ``osl_testbed`` measures ``phi_a`` (motor angle
    [rad]), ``phi_j`` (joint angle times the ratio N [rad]), ``phi_a_dot``, ``phi_j_dot`` [rad/s] and
    is commanded ``V_a`` (knee motor voltage [V]) and ``theta_j_cmd`` (environment / test-rig joint
    angle at t_{k+1} [rad, joint frame]); ``rfsea_linkage`` measures ``theta_m`` [rad], ``x_s`` [m],
    ``tau_m`` [N m], ``F_s`` [N] and is commanded ``tau_m_cmd`` [N m].

    Attributes
    ----------
    T_s : float
        Sample period [s], positive and finite, set by ``__init__``. The node's stamps are the grid
        ``t_k = k * T_s`` (:func:`sea_control.contract.sample_stamp_ns`), *not* the hardware's clock:
        timestamp your own logs against the device if you need its time.
    saturated : bool
        True while the last command exceeded the driver's limit (read after each ``step``; a
        ``saturation`` fault in ``/diagnostics``).
    model : str, optional
        If present, the model the class is written for; a node of another ``model`` refuses it.

    Notes
    -----
    Calls, all from the node's executor thread (never concurrently):

    - ``table()`` (static or class method): a :class:`~sea_control.params.ParamTable` of section
      ``plant_sim``, the adapter's own parameters (limits, device names, calibration, ...). It is
      called without hardware (``sea_run`` and ``--help`` build the table offline): no I/O.
    - ``__init__(values)``: the resolved parameters (the adapter's table, plus the node's own
      ``n_steps``, ``lockstep.*``, ``watchdog.*``, ...; take the names of your table). Open the device.
    - ``measure()`` once at start (its keys are checked against the model's measurement symbols),
      then for every published sample: return y_k as a dict of floats, the state at t_k. Read
      the latest encoder values; do not wait for new ones.
    - ``step(u)``: ``u`` holds the command symbols of sample k. Lockstep mode calls it as soon as
      every command of sample k has come (as fast as the graph computes: with hardware that is not
      real time, use ``mode:=realtime``). Real-time mode calls it on a wall-clock timer at 1/T_s,
      then ``measure()`` for sample k+1 at once. ``step`` must not block: write the command to the
      driver and return (a blocking write delays every later sample and the watchdog).
    - ``safe_command(action, y, gain, last)``: the watchdog's. In real time, when the latest command
      is older than ``watchdog.timeout_s``, the node steps with the dict this returns instead:
      ``action`` is ``watchdog.action`` (``zero_voltage`` or ``damping``), ``y`` the last
      measurement, ``gain`` ``watchdog.damping_v_s_per_rad``, ``last`` the last fresh command. It
      must return a safe command of the model's command symbols, computed, not waited for.
    - ``set_params(changes)``: an accepted runtime change of the adapter's own parameters (the
      node has validated range and cross-checks); raise ``ParamError`` to refuse, changing nothing.
    - ``truth()`` (optional): the true state, for ``publish_truth`` (simulation only). Hardware
      has none: leave it out and ``publish_truth`` is refused with that reason.

    - ``close()`` (optional): when the node stops, however the run ended (``n_steps``, a failure, a
      timeout, a signal), it first steps once with ``safe_command(watchdog.action, ...)``
      (``zero_voltage`` before the first sample), so that the driver does not hold the last command,
      then calls ``close()``: release the device (:func:`stop_adapter`).

    At run time an exception out of ``measure``, ``step`` or ``safe_command``, or a returned value that
    is not a finite float, ends the run (status 3) with one line (:func:`runtime_calls`).
    """

    T_s: float
    saturated: bool

    @staticmethod
    def table() -> ParamTable: ...

    def measure(self) -> Dict[str, float]: ...

    def step(self, u: Mapping[str, float]) -> None: ...

    def safe_command(self, action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]: ...

    def set_params(self, changes: Mapping[str, Any]) -> None: ...


def _where(path: str) -> str:
    return f"plant_sim.adapter = {path!r}"


def _call(path: str, label: str, f: Callable[..., Any], *args: Any, expected: str = "") -> Any:
    """``f(*args)`` of a user's adapter: its ParamError as it is, any other exception a ParamError saying
    ``label raised Type: reason`` (+ ``expected``), so that the node refuses or stops with one line."""
    try:
        return f(*args)
    except ParamError:
        raise
    except Exception as e:
        raise ParamError(f"{_where(path)}: {label} raised {type(e).__name__}: {e}{expected}") from None


def load_class(path: str, model: str) -> type:
    """The adapter class at import path ``path`` (``package.module:ClassName``) for ``model``.

    >>> load_class("sea_control.nodes.plants:OSLAdapter", "osl_testbed").__name__
    'OSLAdapter'
    >>> load_class("sea_control.nodes.plants", "osl_testbed")
    Traceback (most recent call last):
    ...
    sea_control.param_errors.ParamError: plant_sim.adapter = 'sea_control.nodes.plants': not an import path: expected package.module:ClassName
    """
    mod_name, sep, cls_name = path.partition(":")
    if not sep or not mod_name or not cls_name or ":" in cls_name:
        raise ParamError(f"{_where(path)}: not an import path: expected package.module:ClassName")
    try:
        mod = importlib.import_module(mod_name)
    except Exception as e:  # ImportError, or the module's own failure while importing
        raise ParamError(f"{_where(path)}: module {mod_name!r} is not importable: {type(e).__name__}: {e}: "
                         "expected a module on the node's PYTHONPATH") from None
    obj: Any = mod
    for part in cls_name.split("."):
        if not hasattr(obj, part):
            raise ParamError(f"{_where(path)}: module {mod_name!r} ({getattr(mod, '__file__', '?')}) has no "
                             f"{cls_name!r}: expected a class of that name")
        obj = getattr(obj, part)
    if not inspect.isclass(obj):
        raise ParamError(f"{_where(path)}: {cls_name!r} is a {type(obj).__name__}, not a class: expected the "
                         "adapter class (not an instance or a function)")
    missing = [m for m in CLASS_MEMBERS if not callable(getattr(obj, m, None))]
    if missing:
        raise ParamError(f"{_where(path)}: class {cls_name} lacks {', '.join(missing)}: expected the members "
                         f"{', '.join(CLASS_MEMBERS)} (sea_control.nodes.adapters.PlantAdapter)")
    declared = getattr(obj, "model", None)
    if declared is not None and declared != model:
        raise ParamError(f"{_where(path)}: class {cls_name} is written for model {declared!r}, the node runs "
                         f"plant_sim.model = {model!r}: expected an adapter of {model!r} (or set model)")
    return obj


def table_of(cls: type, path: str) -> ParamTable:
    """``cls.table()``, checked: a ParamTable of section ``plant_sim`` without the node's own names."""
    from sea_control.nodes.plants import node_specs

    try:
        t = cls.table()
    except Exception as e:
        raise ParamError(f"{_where(path)}: {cls.__name__}.table() raised {type(e).__name__}: {e}: expected a "
                         "ParamTable, built without hardware") from None
    if not isinstance(t, ParamTable):
        raise ParamError(f"{_where(path)}: {cls.__name__}.table() returned a {type(t).__name__}: expected a "
                         "sea_control.params.ParamTable of section 'plant_sim'")
    if t.section != "plant_sim":
        raise ParamError(f"{_where(path)}: {cls.__name__}.table() has section {t.section!r}: expected 'plant_sim'")
    clash = [n for n in t.names() if n in {"model", "adapter"} | {s.name for s in node_specs()}]
    if clash:
        raise ParamError(f"{_where(path)}: {cls.__name__}.table() declares {', '.join(clash)}, which the node "
                         "declares itself: expected other names")
    return t


def adapter_for(model: str, path: str) -> Tuple[type, ParamTable]:
    """``(class, its table)``: the model's simulated plant for ``path == ""``, else the user's, checked."""
    if not path:
        cls = ADAPTERS[model]
        return cls, cls.table()
    cls = load_class(path, model)
    return cls, table_of(cls, path)


def measurement_symbols(model: str, contract: Any) -> List[str]:
    """The symbols ``measure()`` must return: those of the model's measurement topic."""
    return list(contract.topic(ADAPTERS[model].measurement).symbols())


def make_adapter(cls: type, values: Mapping[str, Any], model: str, contract: Any, path: str) -> Any:
    """The adapter built from ``values``; a user's (``path``) also checked: T_s, saturated, the first
    measure()'s keys, the run length, publish_truth. A built-in one is built alone (its runs unchanged)."""
    if not path:
        return cls(values)
    name = cls.__name__
    obj = _call(path, f"{name}(values)", cls, values)
    missing = [m for m in INSTANCE_MEMBERS if not hasattr(obj, m)]
    if missing:
        raise ParamError(f"{_where(path)}: {name} instance lacks {', '.join(missing)}: expected __init__ to set "
                         f"{', '.join(INSTANCE_MEMBERS)} (sea_control.nodes.adapters.PlantAdapter)")
    T_s = obj.T_s
    if isinstance(T_s, bool) or not isinstance(T_s, (int, float)) or not math.isfinite(T_s) or T_s <= 0:
        raise ParamError(f"{_where(path)}: {name}.T_s = {T_s!r}: expected a positive finite sample period [s]")
    from sea_control.nodes.plants import run_length_reason

    r = run_length_reason(int(values.get("n_steps", 0)), float(T_s), f"{name}.T_s")
    if r:
        raise ParamError(f"plant_sim.{r}")
    try:
        y = obj.measure()
    except Exception as e:
        raise ParamError(f"{_where(path)}: the first {name}.measure() raised {type(e).__name__}: {e}") from None
    want = measurement_symbols(model, contract)
    keys = list(y) if isinstance(y, Mapping) else None
    if keys is None or set(keys) != set(want):
        got = "a " + type(y).__name__ if keys is None else "keys " + ", ".join(map(str, keys))
        raise ParamError(f"{_where(path)}: the first {name}.measure() returned {got}: expected a dict of the "
                         f"{ADAPTERS[model].measurement} symbols {', '.join(want)}")
    r = truth_refusal(cls, values, path)
    if r:
        raise ParamError(r)
    return obj


def truth_refusal(cls: type, values: Mapping[str, Any], path: str) -> Optional[str]:
    """Why ``publish_truth`` cannot be on (the adapter has no truth()), or None."""
    if values.get("publish_truth") and not callable(getattr(cls, "truth", None)):
        return (f"plant_sim.publish_truth = True: the adapter {path} ({cls.__name__}) has no truth() (hardware "
                "has no true state): expected publish_truth false")
    return None


def apply_changes(cls: type, plant: Any, changes: Mapping[str, Any], values: Mapping[str, Any], path: str) -> None:
    """An accepted runtime change: ``publish_truth`` refused without truth(), the adapter's own names to
    its ``set_params`` (which raises ParamError, changing nothing, to refuse)."""
    r = truth_refusal(cls, values, path) if "publish_truth" in changes else None
    if r:
        raise ParamError(r)
    own = set(cls.table().names())
    ch = {k: v for k, v in changes.items() if k in own}
    if not ch:
        return
    # a user's adapter: a refusal with its reason, not an exception out of the executor
    _call(path, f"{cls.__name__}.set_params({ch})", plant.set_params, ch, expected=": expected ParamError to refuse a change")


def section_for(model: str, path: str, section: Mapping[str, Any], user_set: Sequence[str] = ()) -> Dict[str, Any]:
    """``sea_run``: the ``plant_sim`` section for adapter ``path``: the simulated plant's parameters that
    the experiment filled in and the adapter does not declare are dropped; one the user set
    (``user_set``, e.g. ``--set plant_sim.mismatch.b``) is refused, naming the adapter."""
    if not path:
        return dict(section)
    cls, t = adapter_for(model, path)
    sim = set(ADAPTERS[model].table().names()) - set(t.names())
    for k in user_set:
        if k in sim:
            raise ParamError(f"plant_sim.{k} is a parameter of the simulated {model} plant, not of the adapter "
                             f"{path}: expected one of {', '.join(t.names())} (or the node's own)")
    return {k: v for k, v in section.items() if k not in sim}


def _finite_dict(got: Any, want: Sequence[str], what: str, path: str, subset: bool = False) -> Dict[str, float]:
    """``got`` as a dict of finite floats with the keys ``want`` (``subset``: some of them), else ParamError."""
    if not isinstance(got, Mapping) or not (set(got) <= set(want) if subset else set(got) == set(want)):
        desc = "keys " + ", ".join(map(str, got)) if isinstance(got, Mapping) else "a " + type(got).__name__
        raise ParamError(f"{_where(path)}: {what} returned {desc}: expected a dict of {'some of ' if subset else ''}"
                         f"{', '.join(want)}")
    out: Dict[str, float] = {}
    for k in got:
        try:
            out[k] = float(got[k])
        except (TypeError, ValueError):
            out[k] = math.nan
        if not math.isfinite(out[k]):
            raise ParamError(f"{_where(path)}: {what} returned {k} = {got[k]!r}: expected finite floats")
    return out


def runtime_calls(plant: Any, model: str, contract: Any, path: str) -> Tuple[Callable[[], Dict[str, float]],
                                                                          Callable[[Mapping[str, float]], None],
                                                                          Callable[..., Dict[str, float]]]:
    """``(measure, step, safe_command)`` as the node calls them each sample. The built-in plant's bound methods
    (``path == ""``: unchanged, no per-sample cost); a user's wrapped so that whatever goes wrong at run time
    (an exception, a measurement or watchdog command not finite or of other keys) is a
    :class:`~sea_control.params.ParamError` with one line: the node ends the run (status 3) with it, and no
    non-finite value reaches the topics or the driver."""
    if not path:
        return plant.measure, plant.step, plant.safe_command
    name = type(plant).__name__
    meas = measurement_symbols(model, contract)
    cmds = [s for n in ADAPTERS[model].commands for s in contract.topic(n).symbols()]

    def measure() -> Dict[str, float]:
        return _finite_dict(_call(path, f"{name}.measure()", plant.measure), meas, f"{name}.measure()", path)

    def step(u: Mapping[str, float]) -> None:
        _call(path, f"{name}.step()", plant.step, u)

    def safe_command(action: str, y: Mapping[str, float], gain: float, last: Mapping[str, float]) -> Dict[str, float]:
        return _finite_dict(_call(path, f"{name}.safe_command()", plant.safe_command, action, y, gain, last), cmds,
                            f"{name}.safe_command({action!r}, ...)", path, subset=True)

    return measure, step, safe_command


def stop_adapter(plant: Any, path: str, step: Callable[[Mapping[str, float]], None], safe: Callable[..., Dict[str, float]],
                 values: Mapping[str, Any], y: Mapping[str, float], last: Mapping[str, float]) -> Optional[str]:
    """A user's adapter as its node stops: one step with its safe command, then its optional ``close()``.

    ``step`` / ``safe``: the :func:`runtime_calls` wrappers; ``y``: the last measurement (empty before
    the first sample: ``zero_voltage`` then, as ``damping`` needs a rate); ``last``: the last fresh
    command. Nothing for the built-in plants (``path == ""``). Returns the one-line reason of what
    failed (both are tried), or None.
    """
    if not path:
        return None
    errors: List[str] = []
    action = str(values["watchdog.action"]) if y else "zero_voltage"
    try:
        step(safe(action, y, float(values["watchdog.damping_v_s_per_rad"]), last))
    except ParamError as e:
        errors.append(f"the safe command at stop failed: {e}")
    close = getattr(plant, "close", None)
    if callable(close):
        try:
            close()
        except Exception as e:
            errors.append(f"{_where(path)}: {type(plant).__name__}.close() raised {type(e).__name__}: {e}")
    return "; ".join(errors) or None

