"""``sea_analyze BAG [--out DIR] [--format table|json|markdown]`` and ``sea_analyze --compare BAG_A BAG_B``.

Reads a rosbag2 MCAP bag (directory or bare ``.mcap``) in one streaming
pass, recognises the experiment from its recorded parameters, computes that
experiment's metrics with the offline experiments' functions
(:mod:`sea_control.analysis.experiments`) and, for any run, message counts,
drops and gaps per topic, loop timing and ``/diagnostics`` faults
(:mod:`sea_control.analysis.runstats`). Writes ``DIR/summary.json``, PNG+SVG
plots and a self-contained ``DIR/report.html``; prints a table beside the
paper's numbers. A truncated bag is analysed up to its last complete chunk (a
damaged chunk inside an intact frame is skipped), a bag holding only part of
its run is reported as incomplete, and the report says what was recovered and
lost. A bag that holds too little of its run for the experiment's metrics (a
frequency-response run that ends before its first wavelet, a walking run of
fewer than two strides or with a gap) still gets its run statistics, with the
reason in the header and under ``metrics_unavailable``: exit status 3. Bad
input (missing bag, foreign bag, missing topics, wrong types, an unusable
--out) exits 2 with a one-line reason, as does a failing write of the output.

``summary.json`` keys (schema ``sea_analyze/1``): ``schema``, ``bag``,
``experiment``, ``model``, ``configuration``, ``recovery`` (complete,
chunks_read, messages_recovered, bytes_total, bytes_read, bytes_lost,
last_log_time_ns, reason, metadata_yaml_counts), ``topics`` (per topic: type,
count, undecodable (messages skipped), undecodable_first (where the first is: message number, log time,
byte offset, and why), dds_sequence_gaps, dds_sequence_missing, k_first, k_last, k_missing,
k_duplicates, k_gaps_first, receive_interval_p50_s/p99_s/max_s),
``coverage`` (samples_expected = plant_sim.n_steps, samples_recorded, samples_spanned, complete),
``loop_timing`` (loop, latency and period {n, p50_s, p99_s, max_s, mean_s},
samples_with_command, samples_measured), ``diagnostics`` (nodes, faults,
total_faults, nodes_with_errors), ``metrics`` and ``paper`` (experiment
specific, same key paths; empty, with ``metrics_unavailable`` the reason, where the bag holds
too little), ``parameters`` (recorded, per node), ``plots``.
"""
from __future__ import annotations

import argparse
import json
import struct
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

from sea_control.analysis import caveats
from sea_control.bagio import BagError, BagReader, find_mcap
from sea_control.console import print_text
from sea_control.jsonsafe import strict
from sea_control.params import writable_dir

SCHEMA = "sea_analyze/1"


def _fault_kinds(diag: Mapping[str, Any]) -> str:
    """``total (kind n, ...)`` over every node, e.g. ``5479 (saturation 5479)``; ``0`` when there are none."""
    kinds: Dict[str, int] = {}
    for counts in diag.get("faults", {}).values():
        for k, n in counts.items():
            kinds[k] = kinds.get(k, 0) + int(n)
    detail = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items()) if n)
    return f"{diag['total_faults']}" + (f" ({detail})" if detail else "")


def analyse(path: str, progress: bool = True) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """``(summary, series)`` of one bag; raises BagError with a reason for a bag that cannot be analysed."""
    from sea_control.analysis import experiments as X
    from sea_control.analysis.runstats import diagnostics_faults, loop_timing, topic_table
    from sea_control.analysis.signals import extract
    from sea_control.contract import dt_ns_of, load_contract

    reader = BagReader(path)
    contract = load_contract()
    exp, model = X.recognise(reader, contract)
    P = reader.parameters
    need = X.required_topics(exp)
    if need:
        reader.require({n: contract.topics[n].type for n in need}, f"the {exp} analysis")
    T_s = P.get("plant_sim", {}).get("nominal.T_s")
    dt_ns = dt_ns_of(float(T_s)) if T_s else _infer_dt_ns(reader)
    sig, stats, other = extract(reader, contract, dt_ns, progress=progress)
    config = X.configuration(exp, P)
    summary: Dict[str, Any] = {"schema": SCHEMA, "bag": str(path), "experiment": exp, "model": model,
                               "configuration": config, "recovery": reader.recovery.as_dict(),
                               "sample_period_ns": dt_ns}
    summary["replay"] = _replay_of(reader)
    summary["topics"] = topic_table(stats, {n: t.msgtype for n, t in reader.topics.items()})
    summary["coverage"] = coverage(summary["topics"], P)
    lt, lt_series = loop_timing(model, sig)
    summary["loop_timing"] = lt
    summary["diagnostics"] = diagnostics_faults(other.get("/diagnostics", []))
    summary["parameter_changes"] = _param_changes(other.get("/parameter_events", []))
    series: Dict[str, Any] = {"loop": lt_series}
    summary["metrics"], summary["paper"] = {}, {}
    if exp in X.ANALYSERS:
        try:
            metrics, s = X.ANALYSERS[exp](sig, P)
        except X.MetricsUnavailable as e:  # too little of the run for its metrics (cut short, a gap): the run statistics stand
            summary["metrics_unavailable"] = str(e)
        else:
            summary["metrics"], summary["paper"] = metrics, X.paper_values(exp, config)
            series.update(s)
    summary["parameters"] = P
    return strict(summary), series


def coverage(topics: Mapping[str, Mapping[str, Any]], P: Mapping[str, Mapping[str, Any]]) -> Dict[str, Any]:
    """Samples recorded against the run's length (``plant_sim.n_steps``; 0 or absent: unknown).

    ``samples_recorded`` is the number of distinct samples k of the best-covered
    per-sample topic. A run or recorder stopped early, or a bag cut short, shows here
    even when every recorded sample is contiguous (``k_missing`` 0).
    """
    n = int(P.get("plant_sim", {}).get("n_steps") or 0)
    ks = [t for t in topics.values() if t.get("k_last") is not None]
    got = max([int(t["k_last"]) - int(t["k_first"]) + 1 - int(t["k_missing"]) for t in ks] or [0])
    span = max([int(t["k_last"]) - int(t["k_first"]) + 1 for t in ks] or [0])   # first to last sample recorded
    return {"samples_expected": n or None, "samples_recorded": got, "samples_spanned": span,
            "complete": (got >= n) if n else None}


def _infer_dt_ns(reader: BagReader) -> int:
    """Sample period from the stamps of /clock-free per-sample topics when T_s was not recorded (0 = unknown)."""
    from sea_control.nodes.cdr import stamp_of

    stamps: List[int] = []
    for m in reader.messages():
        if m.msgtype == "sensor_msgs/msg/JointState":
            try:
                stamps.append(stamp_of(m.data))
            except struct.error:   # a cut or damaged message (a traceback): extract skips and counts it
                continue
            if len(stamps) > 200:
                break
    d = sorted({b - a for a, b in zip(stamps, stamps[1:]) if b > a})
    return d[0] if d else 0


def _param_changes(msgs: List[Tuple[int, Any]]) -> List[Dict[str, Any]]:
    from rclpy.parameter import parameter_value_to_python

    out = []
    for t_ns, ev in msgs:
        for p in ev.changed_parameters:
            v = parameter_value_to_python(p.value)
            out.append({"log_time_ns": t_ns, "node": ev.node, "name": p.name,
                        "value": list(v) if hasattr(v, "__len__") and not isinstance(v, str) else v})
    return out


# ---------------------------------------------------------------- output
def _flat(d: Any, prefix: str = "") -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    if isinstance(d, Mapping):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
    else:
        out[prefix[:-1]] = d
    return out


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v[:8]) + (", ..." if len(v) > 8 else "") + "]"
    return "-" if v is None else str(v)


def _replay_of(reader: Any) -> Optional[Dict[str, Any]]:
    """``custom_data["sea_control.replay"]`` of a bag written by sea_replay (source, nodes, changes), else None."""
    raw = ((getattr(reader, "metadata", None) or {}).get("custom_data") or {}).get("sea_control.replay")
    try:
        rep = json.loads(raw) if raw else None
    except (TypeError, ValueError):
        return None
    return rep if isinstance(rep, dict) else None


def compare_caveats(summaries: List[Dict[str, Any]]) -> List[str]:
    """Why runs compared side by side are not like for like (another experiment or model), or []."""
    if len(summaries) < 2:
        return []
    out = []
    for key in ("experiment", "model"):
        vals = [str(s.get(key)) for s in summaries]
        if len(set(vals)) > 1:
            out.append(f"the runs are of different {key}s ({', '.join(f'{run_name(s)}: {v}' for s, v in zip(summaries, vals))}): "
                       "their metrics are not comparable, rows of one are '-' for the other")
    return out


def run_name(s: Mapping[str, Any]) -> str:
    """Short name of a run: the bag directory, or its parent when it is sea_run's ``bag``."""
    p = Path(s["bag"])
    return p.parent.name if p.name == "bag" and p.parent.name else p.name


def _papers(summaries: List[Dict[str, Any]]) -> List[Tuple[str, Dict[str, Any]]]:
    seen: Dict[str, Dict[str, Any]] = {}
    for s in summaries:
        seen.setdefault(s.get("configuration") or s["experiment"], _flat(s.get("paper", {})))
    return list(seen.items())


def metric_rows(summaries: List[Dict[str, Any]]) -> List[List[str]]:
    """Rows ``[metric, value per bag..., paper per configuration]`` of the numeric metrics."""
    keys: List[str] = []
    flats = []
    for s in summaries:
        f = {k: v for k, v in _flat(s.get("metrics", {})).items()
             if not k.startswith(("points.", "frequencies_hz", "caveats")) and not isinstance(v, (str, bool))}
        flats.append(f)
        keys += [k for k in f if k not in keys]
    papers = _papers(summaries)
    return [[k] + [_fmt(f.get(k)) for f in flats] + [_fmt(p.get(k)) for _, p in papers] for k in keys]


def render(summaries: List[Dict[str, Any]], fmt: str = "table") -> str:
    """The results as a plain-text table or Markdown (one column per bag, then the paper)."""
    papers = _papers(summaries)
    heads = (["metric"] + [f"{run_name(s)} ({s['configuration'] or s['experiment']})" for s in summaries]
             + (["paper"] if len(papers) == 1 else [f"paper ({c})" for c, _ in papers]))
    rows = metric_rows(summaries)
    trows = []
    for s in summaries:
        for n, t in s["topics"].items():
            dds = t["dds_sequence_missing"]
            dup = t.get("k_duplicates")
            trows.append([run_name(s), n, str(t["count"]) + (f" ({t['undecodable']} undecodable)" if t.get("undecodable") else ""),
                          str(t["k_missing"]), "-" if dup is None else str(dup), "-" if dds is None else str(dds),
                          _fmt(t["receive_interval_p99_s"])])
    # dup (k): messages of a sample already received (a lockstep plant resends y_k when a node is slow), in count
    th = ["bag", "topic", "count", "missing (k)", "dup (k)", "missing (DDS seq)", "recv interval p99 [s]"]
    lines: List[str] = [f"NOTE: {c}" for c in compare_caveats(summaries)]
    for s in summaries:
        state = caveats.truncated(s["recovery"]) or "bag file intact"
        if s.get("replay"):
            rp = s["replay"]
            ch = "; ".join(f"{n}: {', '.join(f'{k}={v}' for k, v in c.items())}" for n, c in (rp.get("changes") or {}).items() if c)
            state = (f"a sea_replay of {rp.get('source')} ({', '.join(rp.get('nodes') or [])} recomputed open loop; "
                     f"changes: {ch or 'none'}; loop latency and faults below are the source run's); " + state)
        if s["recovery"].get("metadata_yaml_problem"):
            state += f" ({s['recovery']['metadata_yaml_problem']})"
        if s["experiment"] == "generic":
            state += "; no known experiment in the recorded parameters: run statistics only, no experiment metrics"
        if s.get("metrics_unavailable"):
            state += f"; NO {s['experiment']} METRICS: {s['metrics_unavailable']}; run statistics only"
        cov = s.get("coverage") or {}
        if cov.get("complete"):
            lost = [f"{n} {t['k_missing']}" for n, t in s["topics"].items() if t.get("k_missing")]
            state += f"; all {cov['samples_expected']} samples of the run" + (
                f" on its best-covered topic; lost in transport (samples): {', '.join(lost)}" if lost else "")
        elif inc := caveats.incomplete(cov, s["recovery"]):
            state += f"; {inc}"
        if (s.get("metrics") or {}).get("samples_missing"):
            state += (f"; the Table III phasors are least-squares fits over the samples received "
                      f"({s['metrics']['samples_missing']} missing)")
        nf = [f"{n} {sym} {c}" for n, t in s["topics"].items() for sym, c in (t.get("non_finite") or {}).items()]
        if nf:
            state += f"; NaN/inf values (samples): {', '.join(nf)}: a metric over them is '-'"
        for n, t in s["topics"].items():   # where the first one is, to look at it (it was a count only)
            if t.get("undecodable_first"):
                state += f"; {t['undecodable']} undecodable {n} message(s) skipped, the first: {t['undecodable_first']}"
        if (s.get("metrics") or {}).get("window_cut_dropped"):
            state += "; the bag ends inside an estimation window: that window has no window end and is not counted"
        for c in (s.get("metrics") or {}).get("caveats") or []:
            state += f"; {c}"
        lt = s["loop_timing"].get("latency") or {}
        lines.append(f"{s['bag']}: {s['experiment']} / {s['model']} / {s['configuration'] or '-'}; {state}; "
                     f"loop latency p50 {_fmt(lt.get('p50_s'))} s p99 {_fmt(lt.get('p99_s'))} s; "
                     f"faults {_fault_kinds(s['diagnostics'])}; parameter changes {len(s.get('parameter_changes', []))}")
    if fmt == "markdown":
        md = lambda h, rs: "\n".join(["| " + " | ".join(h) + " |", "|" + "---|" * len(h)] + ["| " + " | ".join(r) + " |" for r in rs])
        return "\n".join(f"- {x}" for x in lines) + "\n\n" + (md(heads, rows) + "\n\n" if rows else "") + md(th, trows)
    w = lambda rs, h: [max(len(str(r[i])) for r in rs + [h]) for i in range(len(h))]
    tab = lambda h, rs: "\n".join("  ".join(str(c).ljust(x) for c, x in zip(r, w(rs, h))) for r in [h] + rs)
    return "\n".join(lines) + "\n\n" + (tab(heads, rows) + "\n\n" if rows else "") + tab(th, trows)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="sea_analyze", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", nargs="?", help="bag directory or .mcap file")
    ap.add_argument("--compare", nargs=2, metavar=("BAG_A", "BAG_B"), help="two runs side by side")
    ap.add_argument("--out", default=None, help="output directory (default: <bag>_analysis)")
    ap.add_argument("--format", choices=("table", "json", "markdown"), default="table")
    ap.add_argument("--no-plots", action="store_true", help="summary and table only")
    args = ap.parse_args(argv)
    if args.compare and args.bag:
        ap.error("give either BAG or --compare BAG_A BAG_B, not both")
    bags = list(args.compare) if args.compare else ([args.bag] if args.bag else [])
    if not bags:
        ap.error("give a BAG or --compare BAG_A BAG_B")
    first = Path(bags[0])
    if first.name in ("", ".", ".."):          # "." is a bag too (cd into it): name it by its directory
        first = first.resolve()
    # only a .mcap suffix is dropped: runs "a.1" and "a.2" wrote both to "a_analysis"
    stem = first.parent / first.stem if first.suffix == ".mcap" else first
    out = Path(args.out) if args.out else Path(str(stem) + ("_compare" if args.compare else "_analysis"))
    try:
        for b in bags:  # the bag's own error first, before anything about --out
            find_mcap(Path(b))
        err = writable_dir(out)  # before the analysis, not after it
        if err:
            raise BagError(f"--out {out}: {err}")
        results = [analyse(b) for b in bags]
    except BagError as e:
        print(f"sea_analyze: error: {e}", file=sys.stderr)
        return 2
    summaries = [r[0] for r in results]
    try:
        return _write_and_print(args, out, results, summaries)
    except OSError as e:  # e.g. DIR/summary.json is a directory, the disk is full
        print(f"sea_analyze: error: cannot write the analysis to {out}: {e.strerror or e}", file=sys.stderr)
        return 2


def _write_and_print(args: argparse.Namespace, out: Path, results: List[Tuple[Dict[str, Any], Dict[str, Any]]],
                     summaries: List[Dict[str, Any]]) -> int:
    """Write summary.json (and the plots and report) to ``out``, print the table; the exit status."""
    out.mkdir(parents=True, exist_ok=True)
    doc: Any = (summaries[0] if len(summaries) == 1 else
                {"schema": SCHEMA + "/compare", "runs": summaries, "caveats": compare_caveats(summaries)})
    if not args.no_plots:
        from sea_control.analysis.plots import make_plots
        from sea_control.analysis.report import write_report

        files = make_plots([r[1] for r in results], summaries, out)
        for s in summaries:
            s["plots"] = [str(f) for f in files]
        write_report(out / "report.html", summaries, files, render(summaries, "markdown"))
    (out / "summary.json").write_text(json.dumps(doc, indent=2, default=str))
    # a reader that goes away (| head) is not an error: the summary is written, and the status stands
    print_text(json.dumps(doc, indent=2, default=str) if args.format == "json" else render(summaries, args.format)
               + f"\n\nsummary: {out / 'summary.json'}" + ("" if args.no_plots else f"\nreport: {out / 'report.html'}"))
    partial = [f"{s['bag']}: {s['metrics_unavailable']}" for s in summaries if s.get("metrics_unavailable")]
    for p in partial:
        print(f"sea_analyze: no experiment metrics for {p}: run statistics only (status 3)", file=sys.stderr)
    return 3 if partial else 0


if __name__ == "__main__":
    sys.exit(main())
