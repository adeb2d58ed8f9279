#!/usr/bin/env python3
"""Closed-loop check of configs/flex_two_plane (illustrative vehicle): needs numpy.

    .venv/bin/python scripts/check_flex_two_plane.py      # ./scripts/venv.sh makes .venv

Reads configs/flex_two_plane/model.csv as the engine does (an entry is zero at the table's
times where it is not listed, linear in time between all the table's times; entries never
listed are zero) and, frozen at every reference time in the analysis window
10-150 s and halfway between them:
- checks that pitch and yaw do not couple (A and C block-diagonal by plane) and that the yaw
  block equals the pitch block;
- computes the eigenvalues of A: every complex one (the rigid-body attitude mode, the bending
  modes) must have a negative real part; the only real positive one allowed is, per plane, the
  slow drift divergence that the reference rigid-body vehicle has too (attitude control
  without drift feedback), compared here with the rigid-body model of
  configs/saturn_v_rigid/coefficients.csv.
Prints frequency and damping per mode every 10 s; exits 1 if a check fails.
"""

import csv
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(ROOT, "configs", "flex_two_plane", "model.csv")
COEFFICIENTS = os.path.join(ROOT, "configs", "saturn_v_rigid", "coefficients.csv")
N, P, M = 24, 104, 2
HALF, STATIONS = 12, 50
WINDOW = (10.0, 150.0)
DRIFT_LIMIT = 0.05  # 1/s: a slower divergence than this (time to double > 14 s) is the drift mode


def read_model():
    """The table's times and, per entry, its value at each of them (zero where not listed)."""
    listed = {}
    times = []
    with open(MODEL, newline="") as f:
        for r in csv.DictReader(f):
            t = float(r["t_s"])
            if not times or times[-1] != t:
                times.append(t)
            listed.setdefault((r["matrix"], int(r["row"]), int(r["col"])), {})[len(times) - 1] = float(r["value"])
    tables = {key: [at.get(i, 0.0) for i in range(len(times))] for key, at in listed.items()}
    return np.array(times), tables


def matrices(times, tables, t):
    shapes = {"A": (N, N), "B": (N, M), "C": (P, N), "D": (P, M)}
    mats = {k: np.zeros(s) for k, s in shapes.items()}
    for (which, i, j), values in tables.items():
        mats[which][i, j] = np.interp(t, times, values)
    return mats


def rigid_drift_pole(t):
    with open(COEFFICIENTS, newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    ts = np.array([r["t_s"] for r in rows])
    c = {k: np.interp(t, ts, [r[k] for r in rows]) for k in ["velocity_mps", "K1", "K2", "K3", "C1", "C2", "a0", "a1", "b0"]}
    v, k1, k2, k3, c1, c2, a0, a1, b0 = (c[k] for k in ["velocity_mps", "K1", "K2", "K3", "C1", "C2", "a0", "a1", "b0"])
    a = np.array(
        [
            [-c2 * a1, -(c1 + (a0 + b0) * c2), (c1 + c2 * b0) / v],
            [1.0, 0.0, 0.0],
            [-k3 * a1, -(k1 + k2 + (a0 + b0) * k3), (k2 + k3 * b0) / v],
        ]
    )
    ev = np.linalg.eigvals(a)
    return ev[np.abs(ev.imag) < 1e-12].real.max()


def main():
    times, tables = read_model()
    inside = times[(times >= WINDOW[0]) & (times <= WINDOW[1])]
    checks = sorted(set(inside) | set((inside[:-1] + inside[1:]) / 2))
    failures = []
    worst_complex, worst_drift, worst_excess = -np.inf, 0.0, 0.0
    print("t_s   drift 1/s (rigid)   attitude mode      bending modes: f Hz (damping ratio)")
    for t in checks:
        m = matrices(times, tables, t)
        a, c = m["A"], m["C"]
        if np.any(a[:HALF, HALF:]) or np.any(a[HALF:, :HALF]):
            failures.append(f"t = {t} s: A couples the planes")
        pitch_rows = [0, 2] + list(range(4, 4 + STATIONS))
        yaw_rows = [1, 3] + list(range(4 + STATIONS, 4 + 2 * STATIONS))
        if np.any(c[pitch_rows][:, HALF:]) or np.any(c[yaw_rows][:, :HALF]):
            failures.append(f"t = {t} s: C couples the planes")
        if not np.array_equal(a[:HALF, :HALF], a[HALF:, HALF:]) or not np.array_equal(c[pitch_rows][:, :HALF], c[yaw_rows][:, HALF:]):
            failures.append(f"t = {t} s: the yaw block differs from the pitch block")
        ev = np.linalg.eigvals(a[:HALF, :HALF])
        cplx = ev[ev.imag > 1e-9]
        real = ev[np.abs(ev.imag) <= 1e-9].real
        positive = real[real > 0]
        worst_complex = max(worst_complex, cplx.real.max())
        drift = positive.max() if positive.size else 0.0
        rigid = rigid_drift_pole(t)
        worst_drift = max(worst_drift, drift)
        worst_excess = max(worst_excess, drift - rigid)
        if cplx.real.max() >= 0:
            failures.append(f"t = {t} s: an oscillatory eigenvalue has real part {cplx.real.max():.4g} 1/s")
        if positive.size > 1 or drift > DRIFT_LIMIT:
            failures.append(f"t = {t} s: real eigenvalues {positive} 1/s beyond one slow drift divergence")
        if t % 10 == 0:
            cplx = sorted(cplx, key=abs)
            modes = " ".join(f"{abs(z) / (2 * np.pi):5.2f} ({-z.real / abs(z):.3f})" for z in cplx)
            print(f"{t:5.1f} {drift:8.4f} ({rigid:7.4f})   {modes}")
    print(f"largest real part of an oscillatory eigenvalue: {worst_complex:.4f} 1/s")
    print(f"largest drift divergence: {worst_drift:.4f} 1/s (at most {worst_excess:.4f} 1/s above the rigid-body vehicle's)")
    for f in failures:
        print("FAIL:", f)
    if failures:
        sys.exit(1)
    print(f"ok: {len(checks)} times checked in {WINDOW[0]:g}-{WINDOW[1]:g} s")


if __name__ == "__main__":
    main()
