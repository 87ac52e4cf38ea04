"""``colcon build`` (colcon-core from PyPI) installs every executable under
``install/sea_control/lib/sea_control/`` (what ``ros2 run`` needs) and each one starts
from there (issue 4, sec. 9). Built from a copy of the tracked files in a temporary
workspace, never in the repository."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import REPO

NODES = ["plant_sim", "state_estimator", "dob", "fsf_controller", "impedance_controller", "gait_trajectory", "recorder"]
COLCON = Path(sys.executable).with_name("colcon")


@pytest.mark.skipif(not COLCON.exists(), reason="colcon-core is not installed (pip install colcon-core colcon-python-setup-py)")
def test_colcon_build_installs_and_starts_every_node(tmp_path: Path, ros_domain: int):
    src = tmp_path / "ws" / "src" / "sea_control"
    files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        if (REPO / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / f, src / f)
    ws = tmp_path / "ws"
    r = subprocess.run([str(COLCON), "build", "--paths", "src/sea_control", "--build-base", "build", "--install-base", "install"],
                       cwd=ws, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    prefix = ws / "install" / "sea_control"
    lib = prefix / "lib" / "sea_control"
    for n in NODES:
        assert (lib / n).is_file() and os.access(lib / n, os.X_OK), f"{n} not installed under {lib}"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "sea_control").exists()
    assert (prefix / "share" / "sea_control" / "msg_configs" / "topics.yaml").exists()
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(prefix))
    env.pop("SEA_CONTROL_SHARE", None)
    where = subprocess.run([sys.executable, "-c", "import sea_control.share as s; print(s.__file__); print(s.share_dir())"],
                           cwd=tmp_path, env=env, capture_output=True, text=True)
    assert str(site) in where.stdout and str(prefix / "share" / "sea_control") in where.stdout, where.stdout + where.stderr
    procs = {}
    for n in NODES:
        extra = ["-p", f"output:={tmp_path / 'bag'}"] if n == "recorder" else []
        if n in ("state_estimator", "impedance_controller"):
            extra = []
        if n == "dob":
            extra = ["-p", "model:=osl_testbed"]
        if n == "plant_sim":  # alone, lockstep: it would stop after lockstep.timeout_s naming the silent node
            extra = ["-p", "lockstep.timeout_s:=120.0"]
        procs[n] = subprocess.Popen([str(lib / n), "--ros-args"] + extra, cwd=tmp_path, env=env,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(6.0)
        for n, p in procs.items():
            assert p.poll() is None, f"{n} exited early ({p.returncode}): {p.communicate()[0][-2000:]}"
            p.send_signal(signal.SIGINT)
        for n, p in procs.items():
            out = p.communicate(timeout=20)[0]
            assert p.returncode == 0, f"{n}: status {p.returncode}: {out[-2000:]}"
    finally:  # a failure above left the other nodes running, in this test's domain, into the next tests
        for p in procs.values():    # (session 19: a stray state_estimator's /diagnostics failed test_nodes_faults)
            if p.poll() is None:
                p.kill()
                p.communicate()
