"""``sea_run SCENARIO.yaml [--processes|--single-process] [--set node.param=value ...] [--out DIR] [--write-params]``.

Starts a scenario's nodes, runs it to its end (or Ctrl-C), records it with the
``recorder`` node and exits 0 printing the bag path. A run whose recorder could
not write its bag (disk full) fails: status 1 in one process, 4 with separate
processes (as for any node that exits non-zero), with the recorder's reason.

A scenario (``config/run_*.yaml``) is a ROS 2 params file whose ``sea_run``
section names:

- ``experiment``: the offline experiment whose parameter tables define the node
  sections (``sea_control.experiments.<experiment>``), ``params_file``: its
  params file (default ``config/<experiment>.yaml``), and ``configuration``:
  which of the experiment's ``configurations()`` to run (if it has several);
- ``trajectory``: the ``gait_trajectory`` schedule; ``nodes``: the nodes to start;
- ``mode`` (lockstep | realtime), ``executor`` (events | single_threaded),
  ``duration_s`` (0: the trajectory's own length).

Other sections of the scenario file are node sections merged over the
experiment's. Parameters come only from these params files and ``--set``:
``--set section.param=value`` where the section is an experiment section
(``plant_sim``, ``dob``, ``experiment`` ...; resolved and checked by the
experiment's own tables, exactly as ``sea_experiment --set``) or a node name.
The fully resolved parameters of every node are written to
``DIR/params.yaml`` and given to every node as ``--params-file``: the graph
runs exactly the configuration the offline experiment would. That resolution is
:mod:`sea_control.run_config`; this module starts, watches and stops the nodes.
"""
from __future__ import annotations

import argparse
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional

from sea_control.params import ParamError, writable_dir
from sea_control.run_config import (  # noqa: F401  (re-exported: tests and launch/*.launch.py import them from here)
    NODE_MODULES, RUN_TABLE, _node_class, launch_description, launch_nodes, resolve_run, write_params)


def _node_cmd(name: str, params: Path) -> List[str]:
    return [sys.executable, "-m", f"sea_control.nodes.{name}", "--ros-args", "--params-file", str(params)]


def _wait_or_kill(proc: subprocess.Popen, name: str) -> None:
    """Wait 10 s for a node signalled to stop; kill it (and say so) if it has not."""
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        print(f"sea_run: {name} did not stop on SIGINT: killed", file=sys.stderr)


def _last_error(log: Path) -> str:
    """``": <the last error line of log>"`` (a node's one-line reason, or its ERROR log line), or ``""``."""
    try:
        lines = log.read_text(errors="replace").splitlines()
    except OSError:
        return ""
    err = [re.sub(r"^\[ERROR\] \[[^]]*\] ", "", ln.strip()) for ln in lines if ln.startswith("[ERROR]") or ": error:" in ln]
    return f": {err[-1][:500]}" if err else ""


def run_processes(run: Mapping[str, Any], names: List[str], params: Path, out: Path) -> int:
    """Each node in its own process; returns the plant's exit status."""
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    procs: Dict[str, subprocess.Popen] = {}
    order = [n for n in names if n != "plant_sim"] + ["plant_sim"]
    status: Optional[int] = None
    caught: List[int] = []
    # Ctrl-C, SIGTERM and SIGHUP stop the run in order: the recorder first, so the bag is closed and
    # readable. The nodes run in sessions of their own, so a terminal's Ctrl-C or hang-up reaches only
    # sea_run, which then stops them; handlers go in before the first node starts.
    old = {sg: signal.signal(sg, lambda signum, _f: caught.append(signum))
           for sg in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        for n in order:
            f = open(logs / f"{n}.log", "w")
            procs[n] = subprocess.Popen(_node_cmd(n, params), stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
        plant = procs["plant_sim"]
        deadline = time.monotonic() + run["timeout_s"] if run["timeout_s"] else None
        while status is None and not caught:
            status = plant.poll()
            if status:  # the reason is in its log: say it here, not only "run failed"
                print(f"sea_run: plant_sim exited with status {status}{_last_error(logs / 'plant_sim.log')} "
                      f"(log: {logs / 'plant_sim.log'})", file=sys.stderr)
            for n, pr in procs.items():
                rc = pr.poll()
                if n == "plant_sim" or rc is None:
                    continue
                if rc != 0:
                    print(f"sea_run: {n} exited with status {rc}{_last_error(logs / (n + '.log'))} (log: {logs / (n + '.log')})",
                          file=sys.stderr)
                    status = 4
                elif status is None:  # stopped from outside (a signal) while the plant still runs
                    what = "the bag is incomplete" if n == "recorder" else "the run is incomplete"
                    print(f"sea_run: {n} stopped before the end of the run (status 0): {what} (log: {logs / (n + '.log')})",
                          file=sys.stderr)
                    status = 6
            if deadline and time.monotonic() > deadline:
                print(f"sea_run: timeout after {run['timeout_s']} s", file=sys.stderr)
                status = 5
            time.sleep(0.02)
        if caught and status in (None, 6):  # a signal to sea_run: the run was cut short
            print(f"sea_run: {signal.Signals(caught[0]).name}: stopping the run", file=sys.stderr)
            status = 128 + caught[0]
    finally:
        if caught:
            # cut short by a signal: the plant (the driver of the actuator) stops first, then the
            # controllers, so nothing moves while the recorder drains; it takes what is queued or in
            # flight and ends after drain.quiet_s without a message. (Until session 16 the recorder
            # went first and waited out its 5 s drain timeout while a real-time plant kept running:
            # 5-30 s of unrecorded motion after Ctrl-C.)
            for n in ["plant_sim"] + [m for m in order if m not in ("plant_sim", "recorder")]:
                if n in procs and procs[n].poll() is None:
                    procs[n].send_signal(signal.SIGINT)
                    _wait_or_kill(procs[n], n)
        # at the end of the run the recorder first, while every publisher is alive: it drains what is
        # queued or in flight (up to its last sample, see recorder.drain) before the others stop
        if "recorder" in procs and procs["recorder"].poll() is None:
            procs["recorder"].send_signal(signal.SIGINT)
            try:
                rc = procs["recorder"].wait(timeout=60)
                if rc != 0 and status == 0:  # e.g. a write failure (disk full): the bag is incomplete
                    print(f"sea_run: recorder exited with status {rc}: the bag is incomplete "
                          f"(log: {logs / 'recorder.log'})", file=sys.stderr)
                    status = 4
            except subprocess.TimeoutExpired:
                pass
        started = [n for n in order if n in procs]  # all of them, unless a signal came while starting
        for n in started:
            if procs[n].poll() is None:
                procs[n].send_signal(signal.SIGINT)
        for n in started:
            _wait_or_kill(procs[n], n)
        for sg, h in old.items():
            signal.signal(sg, h)
    if status is None:  # a signal while the nodes were starting
        status = 128 + caught[0] if caught else 1
    return int(status)


def run_single(run: Mapping[str, Any], names: List[str], params: Path, nodes: Mapping[str, Mapping[str, Any]]) -> int:
    """Every node in this process on one executor."""
    classes = [_node_class(n) for n in names if n != "recorder"]
    extra = []
    if "recorder" in names:
        from sea_control.bagio import BagError
        from sea_control.nodes import recorder

        def make() -> Any:
            node, writer = _recorder_on_events(recorder, {k: v for k, v in nodes["recorder"].items() if k in recorder.TABLE},
                                               ["--ros-args", "--params-file", str(params)])  # recorded in the bag at once

            def close() -> None:
                writer.close()                             # never raises; a write failure fails the run here
                if writer.error is not None:
                    raise BagError(writer.failure())

            return node, close

        extra.append(make)
    from sea_control.nodes.runner import run_nodes

    return run_nodes(classes, ["sea_run", "--ros-args", "--params-file", str(params)], executor=str(run["executor"]), extra=extra,
                     signal_status=True)


def _recorder_on_events(recorder: Any, overrides: Dict[str, Any], cli_args: Optional[List[str]] = None) -> Any:
    """The recorder node, with its subscription callbacks made EventsExecutor-safe.

    rclpy 7.1's EventsExecutor fails (``SystemError: null argument to internal
    routine``) on a subscription callback that takes the MessageInfo argument,
    which the recorder's do. In one process every node shares one executor, so
    the recorder's ``(data, info)`` callbacks are wrapped to take ``data`` only;
    the recorder then stamps each record with its receive time and no DDS
    sequence number (drops are counted from the header stamps anyway, see
    msg_configs/topics.yaml). Separate processes run the recorder unchanged on the
    SingleThreadedExecutor. ``cli_args`` (the run's ``--params-file``) go to :func:`recorder.make_node`, which
    records every node's section of that file in the bag at once, as in separate processes (it read
    sea_run's own argv until session 18: a run shorter than service discovery lost them).
    """
    import inspect

    from rclpy.node import Node

    orig = Node.create_subscription

    def create_subscription(self: Any, msg_type: Any, topic: str, callback: Any, qos: Any, **kw: Any) -> Any:
        try:
            two = len(inspect.signature(callback).parameters) >= 2
        except (TypeError, ValueError):
            two = False
        cb = (lambda data, _cb=callback: _cb(data, {})) if two else callback
        return orig(self, msg_type, topic, cb, qos, **kw)

    Node.create_subscription = create_subscription  # type: ignore[method-assign]
    try:
        return recorder.make_node(overrides, cli_args=cli_args)
    finally:
        Node.create_subscription = orig  # type: ignore[method-assign]


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="sea_run", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="sea_run scenario (config/run_*.yaml or a path)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--processes", dest="single", action="store_false", default=False, help="each node in its own process (default)")
    g.add_argument("--single-process", dest="single", action="store_true", help="all nodes in this process, one executor")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="section.param=value")
    ap.add_argument("--out", default=None, help="output directory (default runs/<scenario>_<time>)")
    ap.add_argument("--write-params", action="store_true",
                    help="only write DIR/params.yaml (every node's resolved parameters) and exit: the params file "
                         "for starting the scenario's nodes by hand (node --ros-args --params-file DIR/params.yaml)")
    args = ap.parse_args(argv)
    out = Path(args.out or Path("runs") / f"{Path(args.scenario).stem}_{time.strftime('%Y%m%dT%H%M%S')}")
    try:
        err = writable_dir(out)
        if err:
            raise ParamError(f"--out {out}: {err}")
        earlier = [f for f in ("params.yaml", "bag", "logs") if (out / f).exists()]
        if earlier:  # its params.yaml and logs would be overwritten before the recorder refused the bag
            raise ParamError(f"--out {out} holds an earlier run ({', '.join(earlier)}): expected a new directory")
        run, nodes = resolve_run(args.scenario, args.sets, out)
    except (ParamError, FileNotFoundError, ValueError) as e:  # ValueError: a value no table check caught
        print(f"sea_run: error: {e}", file=sys.stderr)
        return 2
    names = list(run["nodes"])
    params = write_params(nodes, out / "params.yaml")
    if args.write_params:
        print(f"sea_run: the resolved parameters of {', '.join(names)} ({run['mode']}); start a node with "
              f"<node> --ros-args --params-file {params}", file=sys.stderr)
        print(params)
        return 0
    print(f"sea_run: {len(names)} nodes, {nodes['plant_sim']['n_steps']} samples, {run['mode']}, "
          f"{'single process' if args.single else 'processes'}; params {params}", file=sys.stderr)
    t0 = time.monotonic()
    status = run_single(run, names, params, nodes) if args.single else run_processes(run, names, params, out)
    wall_s = time.monotonic() - t0
    if status != 0:
        bag = out / "bag"
        if status > 128 and "recorder" in names and bag.exists():   # Ctrl-C, SIGTERM, SIGHUP: cut short
            print(f"sea_run: stopped by {signal.Signals(status - 128).name} (status {status}): the run was cut short; "
                  f"its bag (closed, readable) is {bag}" + (f", logs in {out / 'logs'}" if (out / "logs").exists() else ""),
                  file=sys.stderr)
        else:
            print(f"sea_run: run failed (status {status}); see {out}", file=sys.stderr)
        return int(status)
    print(f"sea_run: done in {wall_s:.2f} s wall", file=sys.stderr)
    if "recorder" in names:
        short = coverage_shortfall(out / "bag", str(run["model"]), int(nodes["plant_sim"]["n_steps"]), names)
        if short:
            print(f"sea_run: warning: the bag holds fewer samples than the run had: {'; '.join(short)} "
                  f"({'real time: a node skips a sample whose input came late, best-effort transport drops, a recorder on a loaded host falls behind' if run['mode'] == 'realtime' else 'lockstep should lose none: see logs/recorder.log'}); "
                  f"sea_analyze {out / 'bag'} names the gaps", file=sys.stderr)
    print(out / "bag" if "recorder" in names else out)
    return 0


def coverage_shortfall(bag: Path, model: str, n_steps: int, nodes: Optional[List[str]] = None) -> List[str]:
    """``"topic n of N (x %)"`` for each per-sample contract topic of ``model`` (published by one of
    ``nodes``, if given) with fewer than ``n_steps`` messages in ``bag`` (its summary counts), or the
    reason the bag could not be read.

    (Until session 16 sea_run said "done" with exit 0 whatever the bag held: a real-time run kept 7-55 %
    of its samples on a slow host, seen only by a later ``sea_analyze``.)"""
    from sea_control.bagio import BagError, BagReader
    from sea_control.contract import load_contract

    try:
        topics = BagReader(bag).topics
    except (BagError, OSError) as e:
        return [f"the bag could not be read ({e})"]
    out = []
    for t in load_contract().topics.values():
        if t.per_sample and model in t.models and (nodes is None or t.publisher in nodes):
            n = topics[t.name].count if t.name in topics else 0
            if n < n_steps:
                out.append(f"{t.name} {n} of {n_steps} ({100.0 * n / max(n_steps, 1):.1f} %)")
    return out


if __name__ == "__main__":
    sys.exit(main())
