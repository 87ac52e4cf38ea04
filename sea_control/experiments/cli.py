"""``sea_experiment NAME [--set section.param=value ...] [--seed N] [--out DIR] [--scenario FILE]``.

One entry point for the offline (pure Python, no ROS) experiments of both
papers. Each experiment module ``sea_control.experiments.<NAME>`` provides:

- ``tables() -> dict[str, ParamTable]``: its parameter sections;
- ``run(params: dict[str, dict], seed: int) -> dict``: the metrics;
- ``PAPER: dict``: the paper's figures for the same metric names;
- ``format_table(summary: dict) -> str``: the results beside the paper.

Defaults come from the tables, then from the scenario file
``config/<NAME>.yaml`` (ROS 2 params-file layout: top-level keys are the
sections, i.e. node names), then from ``--set``. The summary is written to
``DIR/summary.json`` as ``{"experiment", "parameters", "metrics", "paper",
"seed"}``. An invalid ``--set`` exits 2 with a one-line reason and writes no
summary; a summary that cannot be written (``DIR/summary.json`` a directory, a
full disk) exits 2 with a one-line reason, as an unusable ``--out`` does. The summary is written before the
table is printed, so a reader that stops early (``sea_experiment NAME | head``)
loses nothing: the rest of the output is dropped and the exit status stays 0.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any, Dict, List, Mapping, Optional

from sea_control.console import print_text
from sea_control.param_errors import short_repr
from sea_control.params import ParamError, ParamTable, load_params_file, parse_set_args, writable_dir, writable_file, write_file
from sea_control.share import config_path

EXPERIMENTS = (
    "osl_frequency_response",
    "osl_walking_perturbation",
    "osl_dob_walking_limit",
    "rfsea_mass_estimation",
    "rfsea_force_step",
)

#: The plant model of every experiment (:data:`EXPERIMENTS`) and of every ``gait_trajectory`` schedule
#: (``sea_control.nodes.sources.TRAJECTORIES``): the one table ``sea_run``, ``ros2 launch`` and
#: ``sea_analyze`` take a name's plant from (:func:`plant_of`). A new experiment or schedule is added
#: here too; a name missing here is an error naming these, never a guess from its prefix.
PLANTS: Dict[str, str] = {
    "osl_frequency_response": "osl_testbed",
    "osl_walking_perturbation": "osl_testbed",
    "osl_dob_walking_limit": "osl_testbed",
    "osl_zero": "osl_testbed",              # a schedule only: the joint held at zero
    "rfsea_mass_estimation": "rfsea_linkage",
    "rfsea_force_step": "rfsea_linkage",
}


def plant_of(name: str, what: str = "experiment or trajectory") -> str:
    """The plant model (``osl_testbed`` or ``rfsea_linkage``) of experiment or schedule ``name``.

    Raises ParamError naming the known names for a name not in :data:`PLANTS`.

    >>> plant_of("rfsea_mass_estimation"), plant_of("osl_zero")
    ('rfsea_linkage', 'osl_testbed')
    >>> plant_of("rfsea_typo")
    Traceback (most recent call last):
    ...
    sea_control.param_errors.ParamError: unknown experiment or trajectory 'rfsea_typo': expected one of osl_frequency_response, osl_walking_perturbation, osl_dob_walking_limit, osl_zero, rfsea_mass_estimation, rfsea_force_step (sea_control.experiments.cli.PLANTS: the plant of each)
    """
    try:
        return PLANTS[name]
    except (KeyError, TypeError):
        raise ParamError(f"unknown {what} {short_repr(name)}: expected one of {', '.join(PLANTS)} "
                         "(sea_control.experiments.cli.PLANTS: the plant of each)") from None


def load_experiment(name: str) -> ModuleType:
    if name not in EXPERIMENTS:
        raise ParamError(f"unknown experiment {name!r}: expected one of {', '.join(EXPERIMENTS)}")
    return importlib.import_module(f"sea_control.experiments.{name}")


def resolve_params(
    tables: Mapping[str, ParamTable],
    scenario: Optional[Mapping[str, Mapping[str, Any]]] = None,
    overrides: Optional[Mapping[str, Mapping[str, Any]]] = None,
) -> Dict[str, Dict[str, Any]]:
    """Defaults <- scenario file <- overrides, section by section; raises ParamError.

    Across sections: every section that declares ``nominal.T_s`` must hold the same value (the
    plant is stepped once per controller sample, so a filter designed at another T_s is silently
    wrong): :func:`one_sample_time`.
    """
    scenario = scenario or {}
    overrides = overrides or {}
    for src, label in ((scenario, "scenario file"), (overrides, "--set")):
        for section in src:
            if section not in tables and section not in ("sea_run", "**"):
                raise ParamError(f"{label}: unknown section {section!r}: expected one of {', '.join(tables)}")
    # ROS '/**' wildcard (a scenario file's /**, or --set '**.name=value'): applies to every section
    # declaring the name; a name no section declares is an error, not ignored
    shared, shared_set = scenario.get("**", {}), overrides.get("**", {})
    for sh, label in ((shared, "scenario file"), (shared_set, "--set")):
        unknown = [k for k in sh if not any(k in t for t in tables.values())]
        if unknown:
            raise ParamError(f"{label}: /** parameter {unknown[0]!r} is declared by no section: expected a parameter "
                             f"of one of {', '.join(tables)}")
    out: Dict[str, Dict[str, Any]] = {}
    for s, t in tables.items():
        base = {k: v for k, v in shared.items() if k in t}
        base.update(scenario.get(s, {}))
        base.update({k: v for k, v in shared_set.items() if k in t})
        out[s] = t.resolve(overrides.get(s, {}), base=base)
    err = one_sample_time(out)
    if err:
        raise ParamError(err)
    return out


def one_sample_time(params: Mapping[str, Mapping[str, Any]]) -> Optional[str]:
    """Reason string if the sections' ``nominal.T_s`` differ (set it under ``/**`` to change it everywhere)."""
    ts = {s: float(v["nominal.T_s"]) for s, v in params.items() if "nominal.T_s" in v}
    if len(set(ts.values())) <= 1:
        return None
    ref = "plant_sim" if "plant_sim" in ts else next(iter(ts))
    other = ", ".join(f"{s}.nominal.T_s = {v:g}" for s, v in ts.items() if v != ts[ref])
    return (f"{other} differs from {ref}.nominal.T_s = {ts[ref]:g} s: expected one sample time in every section "
            "(each core is stepped once per plant sample; set nominal.T_s under /** to change it everywhere)")


def run_experiment(
    name: str,
    sets: Optional[Mapping[str, Mapping[str, Any]]] = None,
    seed: int = 0,
    scenario_file: Optional[str] = None,
) -> Dict[str, Any]:
    """Run one experiment and return its summary dict (nothing written)."""
    mod = load_experiment(name)
    tables = mod.tables()
    try:
        scenario = load_params_file(config_path(scenario_file or name))
    except FileNotFoundError:
        if scenario_file:  # asked for by name: a misspelling must not run the defaults
            raise
        scenario = {}  # an experiment without its own config/<name>.yaml
    params = resolve_params(tables, scenario, sets)
    metrics = mod.run(params, seed)
    return {"experiment": name, "seed": seed, "parameters": params, "metrics": metrics, "paper": mod.PAPER}


#: Largest --seed: the plants' own ``seed`` parameter has the same bound, so their sum stays a valid seed.
SEED_MAX = 2**31 - 1


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="sea_experiment", description=__doc__.split("\n\n")[0])
    ap.add_argument("name", help=f"one of: {', '.join(EXPERIMENTS)}")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="section.param=value")
    ap.add_argument("--seed", type=int, default=0, help=f"added to the plants' noise seeds (0 <= N <= {SEED_MAX})")
    ap.add_argument("--out", default=None, help="output directory (default runs/<name>)")
    ap.add_argument("--scenario", default=None, help="params file (default config/<name>.yaml)")
    args = ap.parse_args(argv)
    for opt, v in (("--out", args.out), ("--scenario", args.scenario)):
        if v == "":  # it meant the default, silently
            ap.error(f"{opt} is empty: expected a path (or leave {opt} out for the default)")
    out = Path(args.out or Path("runs") / args.name)
    try:
        if not 0 <= args.seed <= SEED_MAX:
            raise ParamError(f"--seed {args.seed} is out of range: expected 0 <= seed <= {SEED_MAX} (a noise generator seed)")
        mod = load_experiment(args.name)
        err = writable_dir(out)  # checked before the run, so that no result is computed and then lost
        if err:
            raise ParamError(f"--out {out}: {err}")
        err = writable_file(out / "summary.json")
        if err:
            raise ParamError(f"--out {out}: {out / 'summary.json'} {err}")
        summary = run_experiment(args.name, parse_set_args(args.sets), args.seed, args.scenario)
    except (ParamError, FileNotFoundError) as e:
        print(f"sea_experiment: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sea_experiment: interrupted: no summary written to {out}", file=sys.stderr)
        return 130
    err = write_file(out / "summary.json", json.dumps(summary, indent=2, sort_keys=False, default=float))
    if err:  # checked before the run, but the directory can change (or the disk fill) meanwhile
        print(f"sea_experiment: error: cannot write the summary {out / 'summary.json'}: {err}: "
              "expected a writable file (the results are lost)", file=sys.stderr)
        return 2
    print_text(mod.format_table(summary) + f"\n\nsummary: {out / 'summary.json'}")  # | head: quiet, status 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
