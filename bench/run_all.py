"""Run every benchmark in bench/ and print one JSON object ``{script: its JSON}``.

Each benchmark prints JSON on stdout; speeds are ratios measured in the same
run (these machines are noisy). ``make bench``; ``--only NAME`` for one.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", default=[], help="bench_<name>.py stem(s) to run")
    args = ap.parse_args()
    results = {}
    for script in sorted(HERE.glob("bench_*.py")):
        if args.only and script.stem not in args.only:
            continue
        proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=HERE.parent)
        if proc.returncode != 0:
            results[script.stem] = {"error": f"exit {proc.returncode}", "stderr_tail": proc.stderr[-2000:]}
            continue
        try:
            results[script.stem] = json.loads(proc.stdout[proc.stdout.index("{"):])
        except (ValueError, json.JSONDecodeError) as e:
            results[script.stem] = {"error": f"no JSON on stdout: {e}", "stdout_tail": proc.stdout[-2000:]}
    print(json.dumps(results, indent=2))
    return 0 if all("error" not in r for r in results.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
