"""Where and how sea_analyze writes: the default output directory of a ``.`` bag and of dotted bag
names, the progress bar (on a terminal only), and the timing histogram's axis with its outliers counted.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from conftest_bags import analyze  # noqa: E402

from sea_control.bagio import BagWriter  # noqa: E402

PY = sys.executable
REPO = Path(__file__).resolve().parents[1]


def test_default_out_of_a_dot_bag_and_of_dotted_names(tmp_path: Path) -> None:
    """``sea_analyze .`` inside a bag directory gave a ValueError traceback; ``run.1`` and ``run.2``
    both wrote ``run_analysis`` (the second replaced the first). Only a .mcap suffix is dropped now."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    for name in ("run.1", "run.2"):
        w = BagWriter(tmp_path / name).open()
        try:
            cid = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", {"depth": 1})
            for k in range(5):
                c = Clock()
                c.clock.nanosec = k
                w.write(cid, serialize_message(c), 10**9 + k)
        finally:
            w.close()
        r = analyze(str(tmp_path / name), "--no-plots")
        assert r.returncode == 0, r.stderr
        assert (tmp_path / f"{name}_analysis" / "summary.json").exists(), r.stdout[-300:]
    r = subprocess.run([PY, "-m", "sea_control.analysis.cli", ".", "--no-plots"], cwd=tmp_path / "run.1",
                       env={**os.environ, "PYTHONPATH": str(REPO)}, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert (tmp_path / "run.1_analysis" / "summary.json").exists()


def test_progress_bar_on_a_terminal_only(rf_bag: Path, tmp_path: Path) -> None:
    import os
    import pty

    cmd = [PY, "-m", "sea_control.analysis.cli", str(rf_bag), "--out", str(tmp_path / "a"), "--no-plots"]
    master, slave = pty.openpty()
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            b = os.read(master, 4096)
        except OSError:
            break
        if not b:
            break
        chunks.append(b)
    p.wait(timeout=120)
    os.close(master)
    tty_err = b"".join(chunks).decode(errors="replace")
    assert p.returncode == 0 and "100.0%" in tty_err and "messages" in tty_err
    r = analyze(str(rf_bag), "--out", str(tmp_path / "b"), "--no-plots")
    assert r.returncode == 0 and "%" not in r.stderr  # not a terminal: no bar


def test_timing_histogram_keeps_its_scale_and_counts_the_outliers(tmp_path: Path) -> None:
    """A lockstep run's start-up wait (seconds) once squeezed every bar of the timing plot into its
    first bin (docs/img, session 8): the axis now ends at 3 x p99 and the legend counts what lies
    outside it, with the extreme value, and the non-finite samples."""
    from sea_control.analysis import plots

    rng = np.random.default_rng(0)
    lat = np.r_[rng.gamma(4.0, 0.2e-3, 20000), 2.0]            # s; one 2 s wait
    per = np.r_[rng.normal(2.2e-3, 0.1e-3, 20000), np.nan, -1.5]
    lo, hi = plots.hist_range([lat * 1e3])
    assert lo == 0.0 and hi == pytest.approx(3.0 * np.percentile(lat * 1e3, 99))
    fin = per[np.isfinite(per)] * 1e3
    lo, hi = plots.hist_range([fin])                            # the -1.5 s sample is cut at -3 x p99 of |x|
    assert lo == pytest.approx(-3.0 * np.percentile(np.abs(fin), 99)) and hi == pytest.approx(fin.max())
    files = plots.timing([{"loop": {"latency_s": lat, "period_s": per}}], [{"bag": "b", "configuration": "c"}], tmp_path)
    svg = next(f for f in files if f.suffix == ".svg").read_text()
    assert "1 beyond the axis, max 2000 ms" in svg
    assert "1 below the axis, min -1500 ms" in svg and "1 not finite" in svg
    assert svg.count("beyond the axis") == 1                   # the period has no high outlier
