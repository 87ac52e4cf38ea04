"""Regenerate the pictures in ``docs/img/`` from real runs, so that none is drawn by hand.

Every picture is a ``sea_analyze`` plot of a bag that ``sea_run`` recorded (lockstep, each
node in its own process, the default scenarios, seed 0), or a composite of such plots:

==============================  ==========================================================
``sea_analyze_bode.png``        ``sea_analyze --compare`` of the full frequency-response
                                runs, DOB off and our default design (11 frequencies x 5
                                repetitions, the README's run)
``sea_analyze_walking.png``     ``sea_analyze`` of the default walking-perturbation run
``sea_analyze_mass_compare.png`` ``sea_analyze --compare`` of the default RFSEA
                                mass-estimation run and its ``sea_replay`` with
                                ``state_estimator.mass_estimator.lam=0.98``
``sea_analyze_report.png``      the plots of report.html in one picture: Bode, mass,
                                angle and torque, loop timing
==============================  ==========================================================

Usage (about 10 min; do not run it beside the test suite or the benchmark)::

    .venv/bin/python tools/docs_images.py [--work runs/docs_img] [--out docs/img] [--domain 220] [--analyse-only]

The bags stay in ``--work``; their directory names are the runs' labels in the plots.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional, Sequence

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _run(cmd: Sequence[str], env: Dict[str, str]) -> None:
    """Run one console script of the package; stop with its output if it fails."""
    print("$ " + " ".join(cmd), flush=True)
    r = subprocess.run([str(BIN / cmd[0]), *cmd[1:]], cwd=REPO, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"docs_images: {cmd[0]} exited with status {r.returncode}:\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")


def safe_work_dir(work: Path) -> Path:
    """``work`` resolved, if replacing it cannot delete the repository or tracked files."""
    w = work.resolve()
    if w == REPO or w in REPO.parents:
        sys.exit(f"docs_images: --work {work} is the repository or holds it: expected a scratch directory such as runs/docs_img")
    tracked = subprocess.run(["git", "ls-files", "--", str(w)], cwd=REPO, capture_output=True, text=True).stdout.strip()
    if tracked:
        sys.exit(f"docs_images: --work {work} holds files git tracks ({tracked.splitlines()[0]} ...): expected a scratch directory")
    return w


def record(work: Path, env: Dict[str, str]) -> None:
    """The runs and the replay, into a fresh ``work``."""
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    fr = "config/run_osl_frequency_response.yaml"
    _run(["sea_run", fr, "--set", "sea_run.configuration=dob_off", "--out", str(work / "dob_off")], env)
    _run(["sea_run", fr, "--out", str(work / "dob_on")], env)
    _run(["sea_run", "config/run_osl_walking_perturbation.yaml", "--out", str(work / "walking")], env)
    _run(["sea_run", "config/run_rfsea_mass_estimation.yaml", "--out", str(work / "rfsea")], env)
    _run(["sea_replay", str(work / "rfsea" / "bag"), "--set", "state_estimator.mass_estimator.lam=0.98",
          "--out", str(work / "rfsea_lam098")], env)


def analyse(work: Path, env: Dict[str, str]) -> Dict[str, Path]:
    """The analyses of the bags in ``work`` (replaced); returns their directories by name."""
    out = {"fr": work / "fr_analysis", "walking": work / "walking_analysis", "mass": work / "mass_analysis"}
    for d in out.values():
        if d.exists():
            shutil.rmtree(d)
    _run(["sea_analyze", "--compare", str(work / "dob_off" / "bag"), str(work / "dob_on" / "bag"), "--out", str(out["fr"])], env)
    _run(["sea_analyze", str(work / "walking" / "bag"), "--out", str(out["walking"])], env)
    _run(["sea_analyze", "--compare", str(work / "rfsea" / "bag"), str(work / "rfsea_lam098"), "--out", str(out["mass"])], env)
    return out


def compose(panels: Sequence[Sequence[Path]], titles: Sequence[Sequence[str]], path: Path) -> Path:
    """The plots in a grid (rows of panels), each under its title, as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows, cols = len(panels), max(len(r) for r in panels)
    fig, axes = plt.subplots(rows, cols, figsize=(8 * cols, 6.5 * rows), squeeze=False)
    for i, row in enumerate(panels):
        for j in range(cols):
            ax = axes[i][j]
            ax.axis("off")
            if j < len(row):
                ax.imshow(plt.imread(str(row[j])))
                ax.set_title(titles[i][j], fontsize=14)
    fig.suptitle("sea_analyze report.html (the plots as embedded in the page)", fontsize=16)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default="runs/docs_img", help="bags and analyses (replaced)")
    ap.add_argument("--out", default="docs/img", help="where the pictures go")
    ap.add_argument("--domain", type=int, default=220, help="ROS_DOMAIN_ID of the runs")
    ap.add_argument("--analyse-only", action="store_true", help="reuse the bags already in --work (after a plot change)")
    args = ap.parse_args(argv)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    work = safe_work_dir(REPO / args.work)
    if not args.analyse_only:
        record(work, env)
    a = analyse(work, env)
    out = REPO / args.out
    out.mkdir(parents=True, exist_ok=True)
    for src, dst in ((a["fr"] / "bode.png", "sea_analyze_bode.png"), (a["walking"] / "time.png", "sea_analyze_walking.png"),
                     (a["mass"] / "mass.png", "sea_analyze_mass_compare.png")):
        shutil.copyfile(src, out / dst)
        print(out / dst)
    print(compose([[a["fr"] / "bode.png", a["mass"] / "mass.png"], [a["fr"] / "time.png", a["fr"] / "timing.png"]],
                  [["sea_analyze --compare DOB_OFF_BAG DOB_ON_BAG: Bode", "sea_analyze --compare: recorded RLS vs sea_replay lam=0.98"],
                   ["angle and torque (frequency-response bags)", "loop timing"]],
                  out / "sea_analyze_report.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
