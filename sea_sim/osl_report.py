"""Regenerate the README tables of the OSL plant / FSF / feedforward / gait area.

``python -m sea_sim.osl_report`` prints Markdown: the parameter tables (from the
ParamTables), Table II beside the paper, the sampled closed-loop compliance
error for each loop latency with and without the predictor, the predictor's
noise gain, the feedforward tracking RMSE and the environment-motor numbers.
All numbers come from running the code; nothing is typed in.

Examples
--------
>>> print(param_table_md(plant_table()).splitlines()[0])
| parameter | default | units | range | description |
"""
from __future__ import annotations

import math
from typing import Dict, List, Sequence

import numpy as np

from sea_control.core.feedforward import ModelInversionFF
from sea_control.core.fsf import FSFController, design_fsf, fsf_table
from sea_control.core.gait import GaitTrajectory, gait_table
from sea_control.core.osl_model import OSLParams
from sea_control.params import ParamTable
from sea_sim.osl_testbed import EFFECTS, OSLTestbed, plant_table

OFF = {f"enable.{e}": False for e in EFFECTS}
TABLE_II = {"K1": 4932.9, "K2": 13719.7, "B1": -5.7, "B2": 21.4}


def param_table_md(t: ParamTable) -> str:
    """Markdown table of a ParamTable (name, default, units, range, description)."""
    rows = ["| parameter | default | units | range | description |", "|---|---|---|---|---|"]
    for s in t.specs:
        rng = "/".join(s.choices) if s.choices else (s.range_text().replace(s.name, "x") if s.min is not None or s.max is not None else "")
        ro = " (read-only)" if s.read_only else ""
        rows.append(f"| `{t.section}.{s.name}` | {s.default} | {s.units} | {rng} | {s.description}{ro} |")
    return "\n".join(rows)


def table_ii_md() -> str:
    d = design_fsf(50.0, 1.59, OSLParams())
    rows = ["| gain | ours | paper (Table II) | difference |", "|---|---|---|---|"]
    for k, ref in TABLE_II.items():
        v = getattr(d, k)
        diff = f"{(v / ref - 1) * 100:+.2f} %" if k != "B1" else f"{v - ref:+.2f} N m s/rad"
        rows.append(f"| {k} | {v:.2f} | {ref} | {diff} |")
    return "\n".join(rows)


def _phasor(t: np.ndarray, x: np.ndarray, w: float) -> complex:
    X = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    c = np.linalg.lstsq(X, x, rcond=None)[0]
    return complex(c[0], c[1])


def compliance_error(latency: int, fsf_set: Dict, f: float, plant_set: Dict | None = None, amp: float = 0.02) -> complex:
    """Simulated theta_j/tau_s divided by the designed (26), sinusoid imposed by the ideal env motor."""
    plant = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": latency, **(plant_set or {})}))
    fsf = FSFController(fsf_table().resolve({"latency_samples": latency, **fsf_set}))
    T, w = plant.T_s, 2 * math.pi * f
    n0, n = int(round(0.5 / T)), int(round(max(3, int(f)) / f / T))
    t, th, tau = [], [], []
    for k in range(n0 + n):
        V = fsf.update(plant.measure(), 0.0, 0.0)
        tn = (k + 1) * T
        plant.step(V, amp * math.sin(w * tn), amp * w * math.cos(w * tn))
        if k >= n0:
            tr = plant.truth()
            t.append(tr["t"]); th.append(tr["theta_j"]); tau.append(tr["tau_s"])
    H = _phasor(np.array(t), np.array(th), w) / _phasor(np.array(t), np.array(tau), w)
    num, den = fsf.design.compliance_tf()
    return H / (np.polyval(num, 1j * w) / np.polyval(den, 1j * w))


# the band-limited phi_j predictor of sea_control/core/env_fit.py at its tested window
BANDLIMITED = {"predictor.enable": True, "predictor.env_model": "bandlimited", "predictor.env_window": 16}


def compliance_md(freqs: Sequence[float] = (0.5, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 50.0)) -> str:
    rows = ["| latency d | FSF | " + " | ".join(f"{f:g} Hz" for f in freqs) + " |", "|---|---|" + "---|" * len(freqs)]
    for d in (1, 2, 3, 4, 5):
        for label, fx in (("paper law", {}), ("predictor, order 3", {"predictor.enable": True}),
                          ("predictor, order 3, window 4", {"predictor.enable": True, "predictor.env_window": 4}),
                          ("predictor, order 2", {"predictor.enable": True, "predictor.env_order": 2}),
                          ("predictor, bandlimited, window 16", BANDLIMITED)):
            try:
                r = [compliance_error(d, fx, f) for f in freqs]
            except Exception as e:  # an unstable design is rejected by the table
                rows.append(f"| {d} | {label} | rejected: {e} |")
                continue
            cells = [f"{(abs(x) - 1) * 100:+.1f} % / {math.degrees(np.angle(x)):+.1f} deg" for x in r]
            rows.append(f"| {d} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def noise_gain_md() -> str:
    """Std of V_c with the motor held by friction, default noise and quantisation."""
    rows = ["| latency d | paper law | predictor order 1 | order 2 | order 3 | order 3, window 3 | order 3, window 4 | order 3, window 6 | bandlimited, window 16 |",
            "|---|---|---|---|---|---|---|---|---|"]
    for d in (1, 2, 3, 4, 5):
        cells: List[str] = []
        for fx in ({}, {"predictor.enable": True, "predictor.env_order": 1},
                   {"predictor.enable": True, "predictor.env_order": 2}, {"predictor.enable": True},
                   {"predictor.enable": True, "predictor.env_window": 3}, {"predictor.enable": True, "predictor.env_window": 4},
                   {"predictor.enable": True, "predictor.env_window": 6}, BANDLIMITED):
            pl = OSLTestbed(plant_table().resolve({"latency_samples": d, "friction.coulomb_nm": 5.0, "friction.stiction_nm": 5.0}))
            try:
                fsf = FSFController(fsf_table().resolve({"latency_samples": d, **fx}))
            except Exception:
                cells.append("unstable")
                continue
            V = []
            for _ in range(1500):
                V.append(fsf.update(pl.measure(), 0.0, 0.0))
                pl.step(V[-1], 0.0)
            cells.append(f"{np.std(V[100:]):.4f} V")
        rows.append(f"| {d} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def predictor_choice_md(freqs: Sequence[float] = tuple(float(f) for f in np.round(np.logspace(np.log10(0.5), np.log10(50.0), 11), 2))) -> str:
    """Combined RMSPE (Table III definition) of the sampled loop vs (26), per latency and predictor setting."""
    configs = [("paper law", {})] + [
        (f"order {o}, window {w}", {"predictor.enable": True, "predictor.env_order": o, "predictor.env_window": w})
        for o, w in ((2, 2), (3, 2), (3, 3), (3, 4), (3, 6))] + [("bandlimited, window 16", BANDLIMITED)]
    f = np.array(freqs)
    rows = ["| latency d | FSF | combined RMSPE (0.5, 5] Hz | combined RMSPE (0.5, 50] Hz |", "|---|---|---|---|"]
    for d in (1, 2, 3, 4, 5):
        for label, fx in configs:
            try:
                e = np.array([abs(compliance_error(d, fx, x) - 1) for x in f])   # |H - Hd| / |Hd|
            except Exception:
                rows.append(f"| {d} | {label} | rejected | rejected |")
                continue
            lo, hi = e[(f > 0.5) & (f <= 5.0)], e[f > 0.5]
            rows.append(f"| {d} | {label} | {100 * np.sqrt(np.mean(lo**2)):.2f} % | {100 * np.sqrt(np.mean(hi**2)):.1f} % |")
    return "\n".join(rows) + f"\n\nFrequencies: {', '.join(f'{x:g}' for x in f)} Hz (no friction, no noise, no mismatch)."


def feedforward_md() -> str:
    p = OSLParams()
    g = GaitTrajectory(gait_table().resolve({"pulse.enable": False}))
    n = int(round(2 * 1.2 / p.T_s)) + 1
    r = g.sample(np.arange(n) * p.T_s)
    ff = ModelInversionFF(p)
    tr = ff.track(r)
    Va, Vj, tau_rmse, ang_rmse = tr["V_a"], tr["V_j"], tr["tau_rmse_nm"], tr["angle_rmse_deg"]
    x0 = ff.state(tr["y0"])
    plant = OSLTestbed(plant_table().resolve({**OFF, "latency_samples": 2}))
    plant.set_state(x0[0], x0[1], r["theta_j"][0], r["theta_j_dot"][0], commands_in_flight=list(Va[:2]))
    err = []
    for k in range(n - 2):
        err.append(plant.truth()["tau_s"] - r["tau_k"][k])
        plant.step(Va[k + 2], r["theta_j"][k + 1], r["theta_j_dot"][k + 1])
    tb = math.sqrt(np.mean(np.square(err)))
    return "\n".join([
        "| run (2 strides, 80 kg, 1.2 s, no pulse) | torque RMSE | angle RMSE | peak V_a / V_j |",
        "|---|---|---|---|",
        f"| nominal ZOH model (9), both motors voltage-driven | {tau_rmse:.2e} N m | {ang_rmse:.2e} deg | {np.max(np.abs(Va)):.1f} V / {np.max(np.abs(Vj)):.1f} V |",
        f"| testbed, all effects off, latency 2, ideal env motor | {tb:.2e} N m | 0 (imposed) | {np.max(np.abs(Va)):.1f} V |",
    ])


def env_motor_md(amp: float = 0.1, f: float = 50.0) -> str:
    p = OSLParams()
    w = 2 * math.pi * f
    v, a = amp * w, amp * w * w
    v_motor = v * p.N
    tau_j = a * p.J_hat
    I = tau_j / p.N / p.K_t
    emf = p.K_t * v_motor
    return (f"A {amp} rad wavelet at {f:g} Hz needs a joint speed of {v:.1f} rad/s ({v_motor:.0f} rad/s = "
            f"{v_motor * 60 / (2 * math.pi):.0f} rpm at the motor, back-EMF {emf:.0f} V) and {a:.0f} rad/s^2, i.e. "
            f"{tau_j:.0f} N m at the joint just to accelerate the environment motor's own reflected inertia J N^2 = "
            f"{p.J_hat:.2f} kg m^2 ({I:.0f} A at K_t = {p.K_t} N m/A). An OSL-class motor at 48 V reaches about "
            f"{48 / p.K_t / p.N:.1f} rad/s at the joint.")


def wavelet_demand_md(amp: float = 0.1, freqs: Sequence[float] = (0.5, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0)) -> str:
    """Knee-motor voltage/current that rendering (26) exactly needs for an ``amp`` rad sinusoid (nominal model)."""
    p = OSLParams()
    d = design_fsf(50.0, 1.59, p)
    num, den = d.compliance_tf()
    rows = ["| f | tau_s | theta_a | V_a | I_a |", "|---|---|---|---|---|"]
    for f in freqs:
        s = 2j * math.pi * f
        tau = amp / (np.polyval(num, s) / np.polyval(den, s))   # tau_s = theta_j / C(s)
        th_a = amp - tau / p.K_s                                # (3)
        phi_a = p.N * th_a                                      # (4)
        I = (p.J * s * s * phi_a + p.b * s * phi_a - tau / p.N) / p.K_t   # (1)
        V = p.R * I + p.K_t * s * phi_a                         # (2)
        rows.append(f"| {f:g} Hz | {abs(tau):.1f} N m | {abs(th_a):.3f} rad | {abs(V):.1f} V | {abs(I):.1f} A |")
    return "\n".join(rows)


def main() -> None:
    for title, text in (("plant_sim", param_table_md(plant_table())), ("fsf_controller", param_table_md(fsf_table())),
                        ("gait_trajectory", param_table_md(gait_table())), ("Table II", table_ii_md()),
                        ("closed-loop compliance error", compliance_md()), ("predictor noise gain", noise_gain_md()),
                        ("predictor choice", predictor_choice_md()),
                        ("feedforward", feedforward_md()), ("environment motor", env_motor_md()),
                        ("wavelet demand", wavelet_demand_md())):
        print(f"### {title}\n\n{text}\n", flush=True)


if __name__ == "__main__":
    main()
