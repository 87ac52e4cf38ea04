"""sea_control.nodes.rt_sched: SCHED_FIFO for every thread, the refusal path, the runaway guard.

Each case runs in its own Python process (the scheduler is a property of the
process's threads, and the guard installs a signal handler). Whether this
machine grants SCHED_FIFO is probed first, in another process, and each test
asserts the behaviour for that answer: on a machine without the rtprio right
the refusal must be reported and every thread left on SCHED_OTHER.
"""
from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from conftest import REPO

#: the highest priority any test here asks for: a user allowed less gets the refusal branch
_PROBE = "import os\ntry:\n    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50)); print(1)\nexcept OSError:\n    print(0)\n"


def _py(code: str, timeout: float = 60.0) -> dict:
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def fifo_allowed() -> bool:
    if not sys.platform.startswith("linux"):
        pytest.skip("SCHED_FIFO and /proc/self/task are Linux")
    return subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True).stdout.strip() == "1"


_THREADS = """
import json, os, threading, time
from sea_control.nodes import rt_sched
ev = threading.Event()
workers = [threading.Thread(target=ev.wait) for _ in range(3)]
for w in workers:
    w.start()
def each_thread(f):  # f(tid) for every live thread (a joined thread may still be listed while it exits)
    out = []
    for t in os.listdir("/proc/self/task"):
        try:
            out.append(f(int(t)))
        except ProcessLookupError:
            pass
    return out
def policies():
    return sorted(set(each_thread(os.sched_getscheduler)))
ok, msg = rt_sched.enter_fifo(PRIO)
during, prio = policies(), each_thread(lambda t: os.sched_getparam(t).sched_priority)
late_policy = []
late = threading.Thread(target=lambda: late_policy.append(os.sched_getscheduler(0)))  # created afterwards: inherits
late.start()
late.join()
rt_sched.leave_fifo()
after = policies()
ev.set()
print(json.dumps({"ok": ok, "msg": msg, "during": during, "prio": prio, "after": after, "in_fifo": rt_sched.in_fifo(),
                  "late": late_policy,
                  "n_threads": len(workers) + 1, "FIFO": os.SCHED_FIFO, "OTHER": os.SCHED_OTHER}))
"""


def test_enter_fifo_sets_every_thread_or_says_why_not(fifo_allowed: bool) -> None:
    r = _py(_THREADS.replace("PRIO", "20"))
    if fifo_allowed:
        assert r["ok"], r["msg"]
        assert r["msg"].startswith("SCHED_FIFO priority 20 on ") and f"on {r['n_threads']} threads" in r["msg"]
        assert r["during"] == [r["FIFO"]] and set(r["prio"]) == {20}
        assert r["late"] == [r["FIFO"]]  # a thread started later (a DDS thread of a new participant) inherits FIFO
    else:
        assert not r["ok"] and "refused" in r["msg"] and "rtprio" in r["msg"], r["msg"]
        assert r["during"] == [r["OTHER"]]
    assert r["after"] == [r["OTHER"]] and not r["in_fifo"]


def test_priority_zero_stays_time_sharing() -> None:
    r = _py(_THREADS.replace("PRIO", "0"))
    assert not r["ok"] and "SCHED_OTHER" in r["msg"] and r["during"] == [r["OTHER"]]


def test_runaway_guard_demotes_a_spinning_process(fifo_allowed: bool) -> None:
    """The executor (main) thread spins without blocking on SCHED_FIFO: the guard demotes the
    process long before the kernel's hard limit would kill it. (A spinning Python *worker*
    thread is not caught while the main thread wakes: each GIL hand-off blocks it, which
    resets RLIMIT_RTTIME; measured. The nodes run no Python worker threads.)"""
    if not fifo_allowed:
        pytest.skip("this machine refuses SCHED_FIFO: no guard to test (the refusal is tested above)")
    r = _py("""
        import json, os, time
        from sea_control.nodes import rt_sched
        hits = []
        rt_sched.install_guard(hits.append)
        ok, msg = rt_sched.enter_fifo(10, guard_s=0.2)
        t0 = time.monotonic()
        while not hits and time.monotonic() - t0 < 3.0:  # spin without blocking: past RLIMIT_RTTIME
            pass
        print(json.dumps({"ok": ok, "hits": hits, "spun_s": time.monotonic() - t0, "policy": os.sched_getscheduler(0),
                          "OTHER": os.SCHED_OTHER, "in_fifo": rt_sched.in_fifo()}))
    """)
    assert r["ok"] and len(r["hits"]) == 1, r
    assert "RLIMIT_RTTIME" in r["hits"][0] and "SCHED_OTHER" in r["hits"][0]
    assert 0.15 < r["spun_s"] < 1.5, r  # the soft limit (0.2 s of CPU), not the 3 s loop bound
    assert r["policy"] == r["OTHER"] and not r["in_fifo"]


def _without_rtprio(fifo_allowed: bool) -> list:
    """A command prefix that runs a process without the right to SCHED_FIFO: none where the
    machine refuses it anyway; where it grants it (root here), ``setpriv`` dropping CAP_SYS_NICE."""
    import shutil

    if not fifo_allowed:
        return []
    if not shutil.which("setpriv"):
        pytest.skip("SCHED_FIFO is granted and there is no setpriv to take the right away")
    pre = ["setpriv", "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice"]
    if subprocess.run(pre + [sys.executable, "-c", _PROBE], capture_output=True, text=True).stdout.strip() != "0":
        pytest.skip("setpriv could not take the SCHED_FIFO right away here")
    return pre


def test_refused_fifo_leaves_every_thread_time_sharing(fifo_allowed: bool) -> None:
    pre = _without_rtprio(fifo_allowed)
    r = subprocess.run(pre + [sys.executable, "-c", textwrap.dedent(_THREADS.replace("PRIO", "20"))], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert not d["ok"] and d["msg"].startswith("SCHED_FIFO priority 20 refused: ") and "rtprio" in d["msg"], d["msg"]
    assert d["during"] == [d["OTHER"]] and d["after"] == [d["OTHER"]]


def test_node_without_rtprio_warns_and_runs(fifo_allowed: bool, ros_domain: int) -> None:
    """A real-time plant_sim on a machine that refuses SCHED_FIFO: one warning with the fix,
    the run completes on SCHED_OTHER and says so in its summary."""
    import re

    pre = _without_rtprio(fifo_allowed)
    r = subprocess.run(pre + [sys.executable, "-m", "sea_control.nodes.plant_sim", "--ros-args", "-p", "mode:=realtime",
                              "-p", "n_steps:=100", "-p", "watchdog.timeout_s:=0.005"],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-2000:]
    assert re.search(r"\[WARN\].*SCHED_FIFO priority 50 refused: .*realtime\.sched_priority:=0", out), out[-2000:]
    s = json.loads(re.search(r"summary: (\{.*\})", out).group(1))
    assert s["samples"] == 100 and "refused" in s["scheduler"], s
