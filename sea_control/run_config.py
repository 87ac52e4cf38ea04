"""Scenario resolution for ``sea_run`` and ``ros2 launch``: a ``config/run_*.yaml`` to every node's parameters.

The ``sea_run`` section's table (:data:`RUN_TABLE`), the mapping of an
experiment's sections onto the nodes (:func:`resolve_run`), and the params file
every node is given (:func:`write_params`). No rclpy import: the node classes'
parameter tables are built offline. The processes themselves are started by
:mod:`sea_control.bringup`, whose docstring describes the scenario file.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

from sea_control.experiments.cli import EXPERIMENTS, plant_of
from sea_control.param_errors import did_you_mean, short_repr
from sea_control.params import ParamError, ParamSpec, ParamTable, load_params_file, parse_set_args
from sea_control.share import config_path

NODE_MODULES = ("plant_sim", "gait_trajectory", "fsf_controller", "dob", "state_estimator", "impedance_controller", "recorder")


def _nodes_ok(v: Mapping[str, Any]) -> Optional[str]:
    """``sea_run.nodes``: known node names, each once, the plant among them (it drives the run)."""
    nodes = list(v["nodes"])
    bad = [n for n in nodes if n not in NODE_MODULES]
    if bad:
        return f"sea_run.nodes: unknown node {bad[0]!r}: expected names from {', '.join(NODE_MODULES)}"
    if len(set(nodes)) != len(nodes):
        return f"sea_run.nodes = {nodes}: a node is named twice: expected each node once"
    if "plant_sim" not in nodes:
        return f"sea_run.nodes = {nodes}: plant_sim is missing: expected the plant, which publishes /clock and ends the run"
    if str(v["experiment"]) not in EXPERIMENTS:   # refused by _model_ok, naming the experiments
        return None
    model = plant_of(str(v["experiment"]))
    loop = _loop_nodes(model)
    lacking = [n for n in loop if n not in nodes]
    if lacking:
        return (f"sea_run.nodes = {nodes}: {', '.join(lacking)} missing: the {model} loop needs "
                f"{', '.join(loop)} (the publishers of the plant's commands and of their inputs)")
    return None


def _loop_nodes(model: str) -> List[str]:
    """The nodes that close the loop of ``model``: the publishers of the plant's per-sample inputs,
    of theirs, and so on (the contract's topics)."""
    from sea_control.contract import load_contract

    c = load_contract()
    need: List[str] = []
    todo = ["plant_sim"]
    while todo:
        for t in c.subscribed_by(todo.pop(), model):
            if t.per_sample and t.publisher not in need + ["plant_sim"]:
                need.append(t.publisher)
                todo.append(t.publisher)
    return need


def _model_ok(v: Mapping[str, Any]) -> Optional[str]:
    """``sea_run.experiment`` one of the experiments; ``sea_run.model`` and ``sea_run.trajectory``: those
    of its plant (:data:`sea_control.experiments.cli.PLANTS`, the one table of every name's plant)."""
    exp = str(v["experiment"])
    if exp not in EXPERIMENTS:   # it was mapped to osl_testbed by its prefix, or refused later for the wrong reason
        return (f"sea_run.experiment = {short_repr(exp)} is not an experiment: expected one of "
                f"{', '.join(EXPERIMENTS)}{did_you_mean(exp, EXPERIMENTS)}")
    model = plant_of(exp)
    if v["model"] != model:
        return (f"sea_run.model = {v['model']!r} does not match sea_run.experiment = {exp!r}: "
                f"expected {model!r} (the experiment's tables are for that plant)")
    from sea_control.nodes.sources import TRAJECTORIES

    if v["trajectory"] in TRAJECTORIES:
        traj_model = plant_of(str(v["trajectory"]), "trajectory")
        if traj_model != model:
            return (f"sea_run.trajectory = {v['trajectory']!r} is a {traj_model} schedule: expected "
                    f"one for sea_run.experiment = {exp!r} ({model})")
    return None


def _trajectory_ok(v: Mapping[str, Any]) -> Optional[str]:
    """``sea_run.trajectory``: one of gait_trajectory's schedules."""
    from sea_control.nodes.sources import TRAJECTORIES

    if v["trajectory"] not in TRAJECTORIES:
        return f"sea_run.trajectory = {v['trajectory']!r} is not allowed: expected one of {', '.join(TRAJECTORIES)}"
    return None


RUN_TABLE = ParamTable("sea_run", [
    ParamSpec("experiment", "osl_frequency_response", "offline experiment whose tables define the node sections"),
    ParamSpec("params_file", "", "experiment params file (default config/<experiment>.yaml)"),
    ParamSpec("configuration", "", "experiment configuration to run ('' = the experiment's only one)"),
    ParamSpec("model", "osl_testbed", "plant model", choices=("osl_testbed", "rfsea_linkage")),
    ParamSpec("trajectory", "osl_frequency_response", "gait_trajectory schedule"),
    ParamSpec("nodes", ["plant_sim", "gait_trajectory", "fsf_controller", "dob", "recorder"], "nodes to start"),
    ParamSpec("mode", "lockstep", "lockstep or realtime", choices=("lockstep", "realtime")),
    ParamSpec("executor", "events", "rclpy executor of every node", choices=("events", "single_threaded")),
    ParamSpec("duration_s", 0.0, "run length (0: the trajectory's length)", "s", 0.0, 1e6),
    ParamSpec("timeout_s", 0.0, "wall-clock limit of the whole run (0: none)", "s", 0.0, 1e6),
], checks=(_trajectory_ok, _model_ok, _nodes_ok))

#: experiment section -> node section (the others map to themselves)
SECTION_NODE = {"experiment": "gait_trajectory"}


def _experiment_sections(run: Mapping[str, Any], scenario: Mapping[str, Mapping[str, Any]],
                         exp_sets: Mapping[str, Mapping[str, Any]]) -> Dict[str, Dict[str, Any]]:
    from sea_control.experiments.cli import load_experiment, resolve_params

    mod = load_experiment(str(run["experiment"]))
    tables = mod.tables()
    doc = load_params_file(config_path(run["params_file"] or run["experiment"]))
    for sect, vals in scenario.items():
        if sect in tables or sect == "**":
            doc.setdefault(sect, {}).update(vals)
    params = resolve_params(tables, {k: v for k, v in doc.items() if k in tables or k == "**"}, exp_sets)
    if not hasattr(mod, "configurations"):  # one configuration; the mapper reads sea_run.configuration
        return {k: dict(v) for k, v in params.items()}
    cfgs = mod.configurations(params)
    name = str(run["configuration"]) or next(iter(cfgs))
    if name not in cfgs:
        raise ParamError(f"sea_run.configuration = {name!r}: expected one of {', '.join(cfgs)}")
    return {k: dict(v) for k, v in cfgs[name].items()}


def _map_osl(secs: Mapping[str, Mapping[str, Any]], run: Mapping[str, Any]) -> Dict[str, Dict[str, Any]]:
    """OSL experiments: sections are node names, ``experiment`` goes to ``gait_trajectory``."""
    nodes: Dict[str, Dict[str, Any]] = {}
    for sect, vals in secs.items():
        nodes.setdefault(SECTION_NODE.get(sect, sect), {}).update(vals)
    nodes.setdefault("dob", {})["model"] = "osl_testbed"
    if run["trajectory"] == "osl_walking_perturbation":
        nodes["gait_trajectory"]["plant_latency_samples"] = nodes["plant_sim"]["latency_samples"]
    return nodes


#: rfsea_mass_estimation runs: (true-mass run of sources.rfsea_scenario, mass estimation on, seed offset of ``simulate``)
RFSEA_CONFIGS = {"increasing": ("increasing", True, 0), "decreasing": ("decreasing", True, 1),
                 "increasing_without": ("increasing", False, 0), "decreasing_without": ("decreasing", False, 1),
                 "unloaded": ("unloaded", True, 2), "calibration": ("calibration", True, 1000)}


def _map_rfsea(secs: Mapping[str, Mapping[str, Any]], run: Mapping[str, Any]) -> Dict[str, Dict[str, Any]]:
    """``rfsea_mass_estimation`` sections -> nodes, as its ``simulate`` composes the loop.

    The mass-estimator and gating specs of the experiment's ``impedance_controller``
    section go to ``state_estimator`` (the node that owns the estimators); the arm PID
    (``arm_controller``) and the impedance specs go to ``impedance_controller``; the
    plant gets the run's load schedule and initial angle. The torque-chain calibration
    is not run by the graph: ``tau_scale`` is a parameter (default 1, --set it from a
    calibration run's summary).
    """
    from sea_control.nodes import sources

    conf = str(run["configuration"]) or "increasing"
    if conf not in RFSEA_CONFIGS:
        raise ParamError(f"sea_run.configuration = {conf!r}: expected one of {', '.join(RFSEA_CONFIGS)}")
    which, estimate, seed_off = RFSEA_CONFIGS[conf]
    ic, se, ex = secs["impedance_controller"], secs["state_estimator"], secs["experiment"]
    est = dict(se)
    est.update({k: v for k, v in ic.items() if k.startswith(("mass_estimator.", "gating."))})
    est["impedance.m_ref"] = ic["impedance.m_ref"]
    est["estimator"] = "rls" if estimate else "none"
    imp = dict(secs["arm_controller"])
    imp.update({k: v for k, v in ic.items() if k.startswith("impedance.")})
    g = dict(ex)
    g.update({k: v for k, v in se.items() if k.startswith("nominal.")})
    g["gating.half_width_s"] = ic["gating.half_width_s"]
    g["run"] = which
    sc = sources.rfsea_scenario(g)
    plant = dict(secs["plant_sim"])
    plant.update({"load.times": list(sc.load_times), "load.masses": [sc.true_mass(t) for t in sc.load_times],
                  "theta_0": sc.theta_init, "seed": int(plant.get("seed", 0)) + seed_off})
    return {"plant_sim": plant, "state_estimator": est, "impedance_controller": imp,
            "dob": {**secs["dob"], "model": "rfsea_linkage"}, "gait_trajectory": g}


MAPPERS = {"rfsea_mass_estimation": _map_rfsea}


def _node_class(name: str) -> Any:
    """The SeaNode class of node ``name`` (:func:`sea_control.nodes.node_class`; every node but the recorder)."""
    from sea_control.nodes import node_class

    cls = node_class(name)
    if cls is None:
        raise ValueError(f"sea_control.nodes.{name} has no node class")
    return cls


def _node_own_names(section: str, run: Mapping[str, Any], adapter: str = "") -> set:
    """Parameters node ``section`` declares (its class's own table, built without ROS) and the
    per-node common ones such as ``stale_timeout_s`` (``mode``/``executor`` come from ``sea_run``
    only). The caller subtracts the experiment's table for the section; what remains (the
    state estimator's ``estimator``, plant_sim's lockstep settings, ...) goes to the node alone.
    ``adapter``: plant_sim's (``--set plant_sim.adapter=...``), whose table replaces the simulated plant's."""
    from sea_control.nodes.base import COMMON_SPECS
    from sea_control.nodes.runner import offline_table

    if section not in NODE_MODULES:  # an experiment-only section (``experiment``): no node behind it
        return set()
    if section == "recorder":
        names = {sp.name for sp in COMMON_SPECS}
    else:  # the read-only switches make_table reads first
        early = {"model": run["model"], "trajectory": run["trajectory"], **({"adapter": adapter} if adapter else {})}
        names = set(offline_table(_node_class(section), early).names())
    return names - {"mode", "executor"}


def _check_node_section(name: str, vals: Mapping[str, Any]) -> None:
    """Raise ParamError naming ``name.param`` for a value node ``name`` would refuse at start: the
    checks of its own table (built offline with the section's ``model``/``trajectory``; the
    recorder's :data:`~sea_control.nodes.recorder.TABLE`), as ``check_overrides`` and the node's
    resolve make them. ``use_sim_time`` and ``qos_overrides.*`` are rcl's; a node's
    ``FOREIGN_SPECS`` (another node's values in its section) are checked for type and range."""
    from sea_control.nodes.cli_args import value_reason

    if name == "recorder":
        from sea_control.nodes.recorder import TABLE as table
        foreign: Sequence[ParamSpec] = ()
    else:
        from sea_control.nodes.runner import offline_table

        cls = _node_class(name)
        table, foreign = offline_table(cls, vals), cls.FOREIGN_SPECS
    own: Dict[str, Any] = {}
    for k, v in vals.items():
        if k == "use_sim_time" or k.startswith("qos_overrides."):
            continue
        r = value_reason(name, table, k, v, foreign)
        if r:
            raise ParamError(r)
        if k in table:
            own[k] = v
    table.resolve(own)  # the table's cross-parameter checks


#: experiment.design_for_plant_latency copies the *simulated* plant's latency_samples and v_supply into the dob
#: and FSF design; with a user's adapter (hardware) those are not the plant's, so the run is refused
_ADAPTER_DESIGN = ("plant_sim.adapter = {adapter!r} with experiment.design_for_plant_latency = true: the dob and FSF "
                   "would be designed for the simulated plant's latency_samples and v_supply, not your hardware's: "
                   "expected --set experiment.design_for_plant_latency=false with dob.latency_samples, "
                   "fsf_controller.latency_samples (the measured loop latency, samples) and dob.v_supply (the "
                   "driver's supply, V) set")


def resolve_run(scenario_file: str, sets: List[str], out: Path) -> Tuple[Dict[str, Any], Dict[str, Dict[str, Any]]]:
    """``(run, node_sections)``: the resolved scenario and every node's parameters."""
    doc = load_params_file(config_path(scenario_file))
    if "sea_run" not in doc:
        raise ParamError(f"{scenario_file}: no 'sea_run' section: expected a sea_run scenario (config/run_*.yaml)")
    all_sets = parse_set_args(sets)
    run = RUN_TABLE.resolve(all_sets.pop("sea_run", {}), base=doc["sea_run"])
    from sea_control.experiments.cli import load_experiment

    tables = load_experiment(str(run["experiment"])).tables()
    exp_sets = {s: v for s, v in all_sets.items() if s in tables}
    node_sets = {s: v for s, v in all_sets.items() if s not in tables}
    for s, vals in exp_sets.items():  # the node's own parameters (watchdog, real-time, ...) of a section both have
        own = _node_own_names(s, run, str(vals.get("adapter", ""))) - set(tables[s].names())
        unknown = [k for k in vals if k not in own and k not in tables[s]]
        for k in unknown:
            if k in ("mode", "executor"):
                raise ParamError(f"{s}.{k}: every node takes {k} from the run: set sea_run.{k} instead")
            raise ParamError(f"{s}.{k} is not a parameter of {s}: expected one of "
                             f"{', '.join(list(tables[s].names()) + sorted(own))}")
        moved = {k: vals.pop(k) for k in [k for k in vals if k in own]}
        if moved:
            node_sets.setdefault(s, {}).update(moved)
    for s in node_sets:
        if s not in NODE_MODULES:
            raise ParamError(f"--set {s}.*: unknown section {s!r}: expected one of {', '.join(list(tables) + list(NODE_MODULES))}")
    secs = _experiment_sections(run, {k: v for k, v in doc.items() if k != "sea_run"}, exp_sets)
    nodes = MAPPERS.get(str(run["experiment"]), _map_osl)(secs, run)
    for sect, vals in doc.items():  # node-only sections of the scenario file
        if sect not in tables and sect not in ("sea_run", "**"):
            nodes.setdefault(sect, {}).update(vals)
    g = nodes.setdefault("gait_trajectory", {})
    g["trajectory"] = run["trajectory"]
    nominal = {k: v for k, v in nodes.get("fsf_controller", nodes.get("plant_sim", {})).items() if k.startswith("nominal.")}
    g.update({k: v for k, v in nominal.items() if k not in g})
    p = nodes.setdefault("plant_sim", {})
    p["model"] = run["model"]
    nodes["recorder"] = {"output": str(out / "bag"), "model": run["model"], **nodes.get("recorder", {})}
    for n in run["nodes"]:
        nodes.setdefault(n, {})
        nodes[n]["mode"] = run["mode"]
        if n != "recorder":  # the plant waits for them before sample 0, every node's outputs for their subscriptions
            nodes[n]["lockstep.expect_nodes"] = [m for m in run["nodes"] if m != n] or [""]
        # the recorder's MessageInfo callbacks (DDS sequence numbers) fail under rclpy 7.1's
        # EventsExecutor ("SystemError: null argument to internal routine"): in lockstep, where
        # the counts are checked from sequence numbers, it runs single-threaded; in real time it
        # takes the EventsExecutor and records receive times only (measured: 97.8-98.2 % fresh
        # commands with a single-threaded recorder beside the graph, 99.3-99.5 % with this)
        rec_st = n == "recorder" and run["mode"] == "lockstep"
        nodes[n]["executor"] = "single_threaded" if rec_st else run["executor"]
        if n != "plant_sim":
            nodes[n]["use_sim_time"] = True
    adapter = str(node_sets.get("plant_sim", {}).get("adapter", p.get("adapter", "")))
    if adapter:  # a user's plant adapter (hardware): its table, not the simulated plant's (nodes/adapters.py)
        from sea_control.nodes.adapters import section_for

        nodes["plant_sim"] = p = section_for(str(run["model"]), adapter, p, list(exp_sets.get("plant_sim", {})))
        if secs.get("experiment", {}).get("design_for_plant_latency"):
            raise ParamError(_ADAPTER_DESIGN.format(adapter=adapter))
    for n, vals in node_sets.items():  # --set node.param=value wins
        nodes.setdefault(n, {}).update(vals)
    for n in [m for m in nodes if m in run["nodes"] or m == "plant_sim"]:  # what each node would refuse, refused now
        try:
            _check_node_section(n, nodes[n])
        except ParamError as e:
            if n == "gait_trajectory" and run["trajectory"] != run["experiment"] and "is not a parameter" in str(e):
                raise ParamError(f"{e} (sea_run.trajectory = {run['trajectory']!r} does not take the parameters of "
                                 f"sea_run.experiment = {run['experiment']!r}: expected its own trajectory)") from None
            raise
    if not p.get("n_steps"):
        p["n_steps"] = _n_steps(run, nodes)
    if "recorder" in run["nodes"] and run["mode"] == "lockstep":
        # on stop the recorder waits for the last sample's messages of every per-sample topic
        from sea_control.contract import sample_stamp_ns

        nodes["recorder"].setdefault("drain.final_stamp_ns", sample_stamp_ns(int(p["n_steps"]) - 1, _T_s(run, nodes)))
    return run, {n: v for n, v in nodes.items() if n in run["nodes"] or n == "plant_sim"}


def _source(run: Mapping[str, Any], nodes: Mapping[str, Mapping[str, Any]]) -> Any:
    from sea_control.nodes import sources

    g = dict(nodes["gait_trajectory"])
    g.pop("trajectory", None)
    for k in ("mode", "executor", "use_sim_time"):
        g.pop(k, None)
    vals = sources.table(str(run["trajectory"])).resolve({k: v for k, v in g.items() if k in sources.table(str(run["trajectory"]))})
    return sources.build(str(run["trajectory"]), vals, lambda s: dict(nodes.get(s, {})))


def _T_s(run: Mapping[str, Any], nodes: Mapping[str, Mapping[str, Any]]) -> float:
    """Sample period [s] of the run (the trajectory source's, as the plant's)."""
    return float(_source(run, nodes).T_s)


def _n_steps(run: Mapping[str, Any], nodes: Mapping[str, Mapping[str, Any]]) -> int:
    src = _source(run, nodes)
    if run["duration_s"] > 0:
        return int(round(run["duration_s"] / src.T_s))
    return src.n_steps()


def write_params(nodes: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {n: {"ros__parameters": dict(v)} for n, v in nodes.items()}
    path.write_text("# written by sea_run: every node's resolved parameters\n" + yaml.safe_dump(doc, sort_keys=True))
    return path


def launch_nodes(scenario: str, sets: Optional[List[str]] = None, out: Optional[str] = None) -> Tuple[Path, List[str]]:
    """``(params file, node names)`` of a scenario: what ``launch/*.launch.py`` starts.

    The same resolution as ``sea_run`` (the experiment's tables, params files,
    ``sets``); the resolved parameters are written to ``out/params.yaml``. Each name
    is also the executable (``ros2 run sea_control <name>``)."""
    outp = Path(out or Path("runs") / f"{Path(scenario).stem}_{time.strftime('%Y%m%dT%H%M%S')}")
    run, nodes = resolve_run(scenario, list(sets or []), outp)
    return write_params(nodes, outp / "params.yaml"), list(run["nodes"])


def launch_description(scenario: str, sets: Optional[List[str]] = None, out: Optional[str] = None) -> Any:
    """A ``launch.LaunchDescription`` of a scenario for ``ros2 launch`` on a Jazzy install:
    one ``launch_ros`` ``Node`` per name of :func:`launch_nodes`, each given its params
    file. The ``launch`` package is not in the PyPI wheels, so only :func:`launch_nodes`
    and the nodes it names are tested here (test_bringup.py); this wrapper is kept to
    these two lines."""
    from launch import LaunchDescription
    from launch_ros.actions import Node

    params, names = launch_nodes(scenario, sets, out)
    return LaunchDescription([Node(package="sea_control", executable=n, name=n, output="screen", parameters=[str(params)])
                              for n in names])
