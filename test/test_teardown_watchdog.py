"""The teardown watchdog of every node process (:func:`sea_control.nodes.runner.teardown_watchdog`).

Fast DDS 2.14 can deadlock destroying a participant while remote ones leave at the same moment:
a node then spins forever after "stopping", in C++, holding the GIL (seen twice in about 100 stops
of test_nodes' five-node graph; gdb: main thread in DomainParticipant::set_listener, a receive
thread in onReaderDiscovery waiting for the mutex it holds). The watchdog is faulthandler's C
thread, so it fires even then. Shown here with a main thread that holds the GIL in C code (a
catastrophic regular expression) for far longer than the timeout.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap
import time

HANG = textwrap.dedent("""
    import re
    from sea_control.nodes import runner
    runner.TEARDOWN_TIMEOUT_S = 1.0
    runner.teardown_watchdog()
    re.match(r"(a+)+$", "a" * 64 + "b")      # C code holding the GIL: minutes (2**64 paths)
    print("not reached")
""")


def test_watchdog_ends_a_teardown_that_hangs_in_c() -> None:
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-c", HANG], capture_output=True, text=True, timeout=60)
    took = time.monotonic() - t0
    assert p.returncode == 1 and "not reached" not in p.stdout, (p.returncode, p.stdout, p.stderr[-2000:])
    assert "Timeout (0:00:01)!" in p.stderr and 'File "<string>", line 6' in p.stderr, p.stderr[-2000:]
    assert took < 30.0, took


def test_watchdog_disarmed_after_a_normal_teardown() -> None:
    p = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import time
        from sea_control.nodes import runner
        runner.TEARDOWN_TIMEOUT_S = 0.5
        runner.teardown_watchdog()
        runner.teardown_watchdog(False)
        time.sleep(1.5)
        print("done")
    """)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "done" in p.stdout and "Timeout" not in p.stderr, p.stderr
