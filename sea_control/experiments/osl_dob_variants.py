"""DOB discretisation comparison: variant x zeta -> largest stable f_q (computed), paper 001.

For each variant of :mod:`sea_control.core.dob` and zeta in {0.7, 1.5}, the
largest stable Q-filter cutoff of the full discrete loop
(:func:`sea_control.core.dob_stability.max_stable_cutoff`) under

- ``modelled``: the testbed's latency and its parameter mismatch;
- ``mismatch_x4``: four times that mismatch (K_t -12 %, R +16 %, J +20 %, b +20 %);
- ``latency+1``: the plant has one sample more latency than the DOB is designed for.

The FSF is the ``fsf_controller`` section of the frequency-response scenario
(its predictor setting included), and the latency-aware variants use its
``dob.q_dc`` (the paper's uses Q(1) = 1). The default variant is the one with the
widest stable bandwidth in the ``modelled`` case (ties broken by
``latency+1``).

Usage::

    python -m sea_control.experiments.osl_dob_variants [--set section.param=value ...]
"""
from __future__ import annotations

import argparse
import json
from typing import Any, Dict, List, Mapping, Optional

from sea_control.core.dob import VARIANTS
from sea_control.core.dob_stability import max_stable_cutoff
from sea_control.experiments import osl_frequency_response as fr
from sea_control.experiments.cli import resolve_params
from sea_control.experiments.osl_loop import OSLLoop
from sea_control.params import load_params_file, parse_set_args
from sea_control.share import config_path

ZETAS = (0.7, 1.5)


def compare(params: Mapping[str, Mapping[str, Any]], f_hi: float = 220.0) -> Dict[str, Dict[str, Dict[str, float]]]:
    """``{variant: {case: {"0.7": f, "1.5": f}}}`` [Hz] (see module docstring)."""
    cfg = fr.configurations(params)["dob_on"]
    loop = OSLLoop.build(cfg, check=False)
    nom, true = loop.plant.nominal, loop.plant.true
    d = int(cfg["plant_sim"]["latency_samples"])
    b = loop._b_extra()
    mm = {k: 4.0 * cfg["plant_sim"][f"mismatch.{k}"] for k in ("K_t", "R", "J", "b")}
    cases = {"modelled": (true, d), "mismatch_x4": (nom.scaled(**mm), d), "latency+1": (true, d + 1)}
    out: Dict[str, Dict[str, Dict[str, float]]] = {}
    for v in VARIANTS:
        out[v] = {}
        for case, (pt, dp) in cases.items():
            q = 1.0 if v == "paper" else float(cfg["dob"]["q_dc"])
            out[v][case] = {str(z): max_stable_cutoff(pt, nom, dp, loop.fsf, z, v, f_hi=f_hi, dob_latency=d, b_extra=b,
                                                      q_dc=q)
                            for z in ZETAS}
    return out


def best_variant(table: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """Widest stable bandwidth under the modelled case, then under latency+1 (the paper's excluded)."""
    def key(v: str) -> tuple:
        return (sum(table[v]["modelled"].values()), sum(table[v]["latency+1"].values()))
    return max((v for v in table if v != "paper"), key=key)


def markdown(table: Mapping[str, Mapping[str, Mapping[str, float]]], latency: int) -> str:
    cases = list(next(iter(table.values())))
    head = "| variant | " + " | ".join(f"{c} zeta {z}" for c in cases for z in ("0.7", "1.5")) + " |"
    lines = [f"Largest stable f_q [Hz] (computed; latency {latency} samples; scan limit 220 Hz)", "", head,
             "|" + "---|" * (1 + 2 * len(cases))]
    for v, row in table.items():
        lines.append(f"| {v} | " + " | ".join(f"{row[c][z]:.1f}" for c in cases for z in ("0.7", "1.5")) + " |")
    lines.append("")
    lines.append(f"default (widest under the modelled case): {best_variant(table)}")
    return "\n".join(lines)


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", dest="sets", action="append", default=[])
    ap.add_argument("--json", default=None, help="also write the table as JSON here")
    args = ap.parse_args(argv)
    params = resolve_params(fr.tables(), load_params_file(config_path("osl_frequency_response")), parse_set_args(args.sets))
    table = compare(params)
    print(markdown(table, int(params["plant_sim"]["latency_samples"])))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(table, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
