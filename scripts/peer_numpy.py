#!/usr/bin/env python3
"""The numpy peer of windload: the Monte Carlo a loads engineer would write instead of it.

    peer_numpy.py CONFIG --winds N [--seed S] [--chunk C] [--json] [--check-wind OUT.csv]

It exists so that windload's speed has a fair yardstick: the same physics and the same step
construction, written the ordinary competent way in numpy (one BLAS thread, so its rate is
per core like a one-thread windload run), with no envelopes and no heroics.

What it does, for a config whose vehicle is `rigid_body` or `state_space`:

- setup (`setup_s`): reads the config (tomllib) and the vehicle tables (CSV, or Parquet via
  pyarrow), evaluates the model at every output time t_k and step midpoint, and builds per
  step the transition Φ_k and the forcing Γ0_k, Γ1_k of a wind linear over the step from one
  augmented matrix exponential (Van Loan; A at the step's midpoint, B linear from its start
  to its end, as windload's forcing terms), batched through scipy.linalg.expm; C_k, D_k and
  the offsets at the output times. Everything is stored as stacked arrays.
- winds (`wind_s`): N winds of the config's `stochastic` source without turbulence (jet +
  gust along one direction, the source's distributions, truncated normals by rejection),
  drawn with numpy's default_rng(seed): the same distributions as windload, not the same
  draws. Profiles live on the config's altitude grid only (windload also adds the jet's peak
  and the gust's points to a profile's altitudes; here a gust is resolved at the grid step),
  are projected onto the model's wind planes with `flight_azimuth_deg` and sampled at
  the reference altitude of every output time (linear interpolation, as np.interp).
- propagation (`propagate_s`): a chunk of winds as one array Z (n × chunk); per step
  Z ← Φ_k Z + Γ0_k w_k + Γ1_k w_{k+1} and U_k = C_k Z + D_k w_k + off_k, keeping the running
  maximum and minimum of every output (resultants √(a² + b²) from their components).

winds/s is N / (wind_s + propagate_s): setup is left out, as windload's winds/s leaves out
its own (config, tables, propagator, accuracy check; windload's does count its pilot run and
the writing of its outputs, which the peer has no counterpart of). The FLOP count is the dense one numpy performs,
2·(n² + 2nm + p(n+m)) per step (p the linear outputs; resultants and peaks not counted)
times the K steps; GFLOP/s is that count over the propagation's time.

`--check-wind OUT.csv` writes the first wind's profile as an east/north wind-profile CSV
(`altitude_m,u_mps,v_mps`, numbers in shortest round-trip form) that
`windload simulate CONFIG --wind OUT.csv --out H.parquet` reads, so the peer's peaks for that
wind can be compared with windload's (scripts/check_peer.sh); `--json` then also reports
that wind's peaks.
"""

import os

# One BLAS thread, set before numpy loads its BLAS: a per-core rate, like one windload thread.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.linalg import expm  # noqa: E402

# ---------------------------------------------------------------------------------------
# Tables


def read_table(path):
    """A table as {column: list of str} (CSV with `#` comment lines) or numpy arrays (Parquet)."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        t = pq.read_table(path)
        return {name: t.column(name).to_pylist() for name in t.column_names}
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(line for line in f if not line.lstrip().startswith("#") and line.strip())]
    header, body = rows[0], rows[1:]
    return {h.strip(): [r[i].strip() for r in body] for i, h in enumerate(header)}


def numeric(table, name):
    return np.array([float(v) for v in table[name]], dtype=float)


def interp_rows(x, values, t):
    """`values` (rows along axis 0 at abscissae `x`) at times `t`, linear between rows and
    clamped at the ends: windload's rule (a row itself at weight 0)."""
    t = np.asarray(t, dtype=float)
    last = len(x) - 1
    i = np.clip(np.searchsorted(x, t, side="right") - 1, 0, max(last - 1, 0))
    if last == 0:
        return np.repeat(values[:1], len(t), axis=0)
    f = (t - x[i]) / (x[i + 1] - x[i])
    f = np.where(t <= x[0], 0.0, f)
    i = np.where(t >= x[last], last, i)
    f = np.where(t >= x[last], 0.0, f)
    hi = values[np.minimum(i + 1, last)]
    lo = values[i]
    f = f.reshape((-1,) + (1,) * (values.ndim - 1))
    return np.where(f == 0.0, lo, lo + f * (hi - lo))


# ---------------------------------------------------------------------------------------
# Vehicle models: functions of time giving stacked A, B (and C, D, offsets)


class RigidBody:
    """The rigid-body pitch plane (states θ', θ, y'; one pitch-plane wind input)."""

    COEFFICIENTS = ["velocity_mps", "dynamic_pressure_pa", "K1", "K2", "K3", "C1", "C2", "a0", "a1", "b0"]

    def __init__(self, vehicle, base):
        coef = read_table(base / vehicle["coefficients"])
        self.t = numeric(coef, "t_s")
        self.altitude_m = numeric(coef, "altitude_m")
        self.coef = np.stack([numeric(coef, c) for c in self.COEFFICIENTS], axis=1)
        st = read_table(base / vehicle["stations"])
        ts, xs = numeric(st, "t_s"), numeric(st, "station_m")
        mg, md = numeric(st, "M_gamma_Nm_per_rad"), numeric(st, "M_delta_Nm_per_rad")
        ref = None
        if vehicle.get("reference_loads"):
            r = read_table(base / vehicle["reference_loads"])
            ref = (numeric(r, "t_s"), numeric(r, "station_m"), numeric(r, "M_ref_Nm"))
        self.stations = []
        for x in np.unique(xs):
            sel = xs == x
            entry = [x, ts[sel], np.stack([mg[sel], md[sel]], axis=1), None]
            if ref is not None:
                rs = ref[1] == x
                entry[3] = (ref[0][rs], ref[2][rs][:, None])
            self.stations.append(entry)
        self.n, self.m = 3, 1
        self.inputs = ["pitch"]
        self.outputs = [(q, None) for q in ("pitch_rate", "pitch_angle", "drift_rate", "angle_of_attack",
                                             "control_angle", "q_alpha", "wind")]
        self.outputs += [("bending_moment", float(s[0])) for s in self.stations]
        self.p = len(self.outputs)
        self.resultants = []

    def altitude(self, t):
        return np.interp(t, self.t, self.altitude_m)

    def _coefficients(self, t):
        k = interp_rows(self.t, self.coef, t)
        return [k[:, j] for j in range(k.shape[1])]

    def dynamics(self, t):
        v, q, k1, k2, k3, c1, c2, a0, a1, b0 = self._coefficients(t)
        a = np.zeros((len(t), 3, 3))
        a[:, 0, 0] = -c2 * a1
        a[:, 0, 1] = -(c1 + (a0 + b0) * c2)
        a[:, 0, 2] = (c1 + c2 * b0) / v
        a[:, 1, 0] = 1.0
        a[:, 2, 0] = -k3 * a1
        a[:, 2, 1] = -(k1 + k2 + (a0 + b0) * k3)
        a[:, 2, 2] = (k2 + k3 * b0) / v
        b = np.zeros((len(t), 3, 1))
        b[:, 0, 0] = -(c1 + c2 * b0) / v
        b[:, 2, 0] = -(k2 + k3 * b0) / v
        return a, b

    def outputs_at(self, t):
        v, q, k1, k2, k3, c1, c2, a0, a1, b0 = self._coefficients(t)
        zero, one = np.zeros_like(v), np.ones_like(v)
        # Rows (C | D) of γ = θ − y'/V + w/V and δ = a1 θ' + (a0+b0) θ − (b0/V) y' + (b0/V) w.
        gamma = np.stack([zero, one, -1.0 / v, 1.0 / v], axis=1)
        delta = np.stack([a1, a0 + b0, -b0 / v, b0 / v], axis=1)
        rows = [np.stack([one, zero, zero, zero], axis=1), np.stack([zero, one, zero, zero], axis=1),
                np.stack([zero, zero, one, zero], axis=1), gamma, delta, q[:, None] * gamma,
                np.stack([zero, zero, zero, one], axis=1)]
        offsets = [zero] * 7
        for _, st, m, ref in self.stations:
            mgd = interp_rows(st, m, t)
            rows.append(mgd[:, 1:2] * delta + mgd[:, 0:1] * gamma)
            offsets.append(zero if ref is None else interp_rows(ref[0], ref[1], t)[:, 0])
        cd = np.stack(rows, axis=1)  # (T, p, n + m)
        return cd[:, :, :3], cd[:, :, 3:], np.stack(offsets, axis=1)


class StateSpace:
    """A tabulated state-space model: long table t_s,matrix,row,col,value; an entry absent at
    a table time is zero there; linear in time between the table's times."""

    def __init__(self, vehicle, base):
        self.n, self.m = len(vehicle["states"]), len(vehicle["inputs"])
        self.inputs = list(vehicle["inputs"])
        linear = [(o["quantity"], o.get("station_m")) for o in vehicle["outputs"]]
        self.p = len(linear)
        tab = read_table(base / vehicle["matrices"])
        t = numeric(tab, "t_s")
        self.times, time_of = np.unique(t, return_inverse=True)
        rows = np.array([int(float(v)) for v in tab["row"]])
        cols = np.array([int(float(v)) for v in tab["col"]])
        values = numeric(tab, "value")
        shapes = {"A": (self.n, self.n), "B": (self.n, self.m), "C": (self.p, self.n), "D": (self.p, self.m)}
        self.mats = {k: np.zeros((len(self.times),) + s) for k, s in shapes.items()}
        names = np.array(tab["matrix"])
        for k in shapes:
            sel = names == k
            self.mats[k][time_of[sel], rows[sel], cols[sel]] = values[sel]
        traj = read_table(base / vehicle["trajectory"])
        self.traj_t, self.traj_alt = numeric(traj, "t_s"), numeric(traj, "altitude_m")
        # Derived outputs: per output of the first component, the partner at its station.
        self.resultants = []
        derived = []
        for r in vehicle.get("resultants", []):
            qa, qb = r["of"]
            for ja, (q, s) in enumerate(linear):
                if q == qa:
                    jb = next(j for j, (q2, s2) in enumerate(linear) if q2 == qb and s2 == s)
                    self.resultants.append((ja, jb))
                    derived.append((r["quantity"], s))
        self.outputs = linear + derived

    def altitude(self, t):
        return np.interp(t, self.traj_t, self.traj_alt)

    def dynamics(self, t):
        return interp_rows(self.times, self.mats["A"], t), interp_rows(self.times, self.mats["B"], t)

    def outputs_at(self, t):
        return interp_rows(self.times, self.mats["C"], t), interp_rows(self.times, self.mats["D"], t), \
            np.zeros((len(t), self.p))


# ---------------------------------------------------------------------------------------
# Step matrices


def van_loan(a_mid, b0, b1, h):
    """Φ, Γ0, Γ1 of every step at once: the top block row of
    expm([[A h, b0 h, b1 h, 0, 0, 0, 0], [0, 0, I, 0], [0, 0, 0, I], [0, 0, 0, 0]]) gives
    F1 E, F2 E, F3 E with F_j = h ∫ e^{A h (1−σ)} σ^{j−1}/(j−1)! dσ, E = [b0 b1]; then
    Γ0 = (F1 − 2F2 + 2F3) b0 + (F2 − 2F3) b1 and Γ1 = (F2 − 2F3) b0 + 2F3 b1, exact for a
    wind and a B linear over the step and a constant A (windload's construction)."""
    steps, n, m = b0.shape
    e = 2 * m
    size = n + 3 * e
    aug = np.zeros((steps, size, size))
    aug[:, :n, :n] = a_mid * h
    aug[:, :n, n:n + m] = b0 * h
    aug[:, :n, n + m:n + e] = b1 * h
    for i in range(2 * e):
        aug[:, n + i, n + e + i] = 1.0
    x = expm(aug)

    def f(j, which):
        c = n + (j - 1) * e + which * m
        return x[:, :n, c:c + m]

    f1b0, f2b0, f3b0, f2b1, f3b1 = f(1, 0), f(2, 0), f(3, 0), f(2, 1), f(3, 1)
    gamma0 = f1b0 - 2.0 * f2b0 + 2.0 * f3b0 + f2b1 - 2.0 * f3b1
    gamma1 = f2b0 - 2.0 * f3b0 + 2.0 * f3b1
    return x[:, :n, :n].copy(), gamma0, gamma1


def build(cfg, base):
    vehicle = cfg["vehicle"]
    kind = vehicle["model"]
    if kind == "rigid_body":
        model = RigidBody(vehicle, base)
    elif kind == "state_space":
        model = StateSpace(vehicle, base)
    else:
        sys.exit(f"peer_numpy: vehicle.model = {kind!r}: only rigid_body and state_space")
    an = cfg["analysis"]
    start, end, h = float(an["start_s"]), float(an["end_s"]), float(an["output_step_s"])
    steps = int(round((end - start) / h))
    t = start + h * np.arange(steps + 1)
    # A at the midpoint, B from t_k to t_k + h, as windload's step (t_k + h, not t_{k+1}).
    a_mid, _ = model.dynamics(t[:-1] + 0.5 * h)
    _, b_all = model.dynamics(np.concatenate([t[:1], t[:-1] + h]))
    phi, g0, g1 = van_loan(a_mid, b_all[:-1], b_all[1:], h)
    c, d, off = model.outputs_at(t)
    z0 = np.array(an.get("initial_state", [0.0] * model.n), dtype=float)
    return model, t, h, phi, g0, g1, c, d, off, z0


# ---------------------------------------------------------------------------------------
# Winds


def draw(dist, rng, size):
    """`size` draws of one of windload's distributions (truncation by rejection)."""
    kind = dist["dist"]
    if kind == "fixed":
        return np.full(size, float(dist["value"]))
    if kind == "uniform":
        return dist["min"] + (dist["max"] - dist["min"]) * rng.random(size)
    lo, hi = dist.get("min", -np.inf), dist.get("max", np.inf)
    out = np.empty(size)
    todo = np.arange(size)
    while todo.size:
        z = rng.standard_normal(todo.size)
        x = np.exp(dist["mu"] + dist["sigma"] * z) if kind == "log_normal" else dist["mean"] + dist["std_dev"] * z
        ok = (x >= lo) & (x <= hi)
        out[todo[ok]] = x[ok]
        todo = todo[~ok]
    return out


def altitude_grid(winds):
    """The ensemble's altitude grid: bottom to top every step, the top always included."""
    bottom = float(winds.get("grid_bottom_m", 0.0))
    top = float(winds.get("grid_top_m", 20000.0))
    step = float(winds.get("grid_step_m", 25.0))
    n = int(math.floor((top - bottom) / step * (1.0 + 1e-12)))
    pts = bottom + step * np.arange(n + 1)
    if top - pts[-1] > 1e-9 * step:
        pts = np.append(pts, top)
    return pts


def gust_speed(shape, amp, length, centre, h):
    """Gust speed (N × G) at grid altitudes h: 1-cosine or quasi-square, zero outside."""
    x = h[None, :] - (centre - 0.5 * length)[:, None]
    length = length[:, None]
    inside = (x > 0.0) & (x < length)
    if shape == "one_minus_cosine":
        g = 0.5 * amp[:, None] * (1.0 - np.cos(2.0 * np.pi * x / length))
    else:
        edge = np.minimum(float(shape["quasi_square"]["edge_m"]), 0.5 * length)
        ramp = np.minimum(x / edge, (length - x) / edge) if np.all(edge > 0) else np.ones_like(x)
        g = amp[:, None] * np.minimum(ramp, 1.0)
    return np.where(inside, g, 0.0)


class Winds:
    """Jet + gust profiles of the stochastic source, projected and sampled at the outputs."""

    def __init__(self, cfg, model, t, seed):
        winds = cfg["winds"]
        sources = [s for s in winds["sources"] if s.get("kind") == "stochastic"]
        if not sources:
            sys.exit("peer_numpy: the config's [winds] has no kind = \"stochastic\" source")
        self.source = sources[0]
        self.grid_m = altitude_grid(winds)
        alt = model.altitude(t)
        if alt.min() < self.grid_m[0] or alt.max() > self.grid_m[-1]:
            sys.exit(f"peer_numpy: the flight ({alt.min():.0f}-{alt.max():.0f} m) leaves the wind grid")
        # Linear interpolation weights of the output altitudes on the grid (np.interp's rule),
        # found once: every profile shares the grid.
        i = np.clip(np.searchsorted(self.grid_m, alt, side="right") - 1, 0, len(self.grid_m) - 2)
        self.i, self.f = i, (alt - self.grid_m[i]) / (self.grid_m[i + 1] - self.grid_m[i])
        self.azimuth_rad = math.radians(float(cfg["vehicle"]["flight_azimuth_deg"]))
        self.inputs = model.inputs
        self.rng = np.random.default_rng(seed)

    def chunk(self, count, block=256):
        """`count` winds: the first one's grid speeds, their directions, and the plane winds
        at the output times, (K+1) × m × count. The profiles are made `block` winds at a
        time, so their temporaries (block × grid points) stay in cache."""
        s, rng, h = self.source, self.rng, self.grid_m
        from_deg = draw(s.get("direction_from_deg", {"dist": "fixed", "value": 270.0}), rng, count)
        params = {}
        if "jet" in s:
            for k in ("peak_speed_mps", "peak_altitude_m", "thickness_m"):
                params["jet_" + k] = draw(s["jet"][k], rng, count)
        if "gust" in s:
            for k in ("amplitude_mps", "length_m", "altitude_m"):
                params["gust_" + k] = draw(s["gust"][k], rng, count)
        at_outputs = np.empty((len(self.i), count))  # (K+1) × count
        first = None
        for lo in range(0, count, block):
            hi = min(lo + block, count)
            speed = np.zeros((hi - lo, len(h)))
            if "jet" in s:
                v, hp, th = (params["jet_" + k][lo:hi] for k in ("peak_speed_mps", "peak_altitude_m", "thickness_m"))
                speed += v[:, None] * np.exp(-4.0 * math.log(2.0) * ((h[None, :] - hp[:, None]) / th[:, None]) ** 2)
            if "gust" in s:
                amp, length, centre = (params["gust_" + k][lo:hi] for k in ("amplitude_mps", "length_m", "altitude_m"))
                speed += gust_speed(s["gust"].get("shape", "one_minus_cosine"), amp, length, centre, h)
            at_outputs[:, lo:hi] = (speed[:, self.i] * (1.0 - self.f) + speed[:, self.i + 1] * self.f).T
            if first is None:
                first = speed[0].copy()
        # Unit air velocity toward (east, north) of a wind from `from_deg`, then its plane parts.
        d = np.radians(from_deg)
        east, north = -np.sin(d), -np.cos(d)
        sa, ca = math.sin(self.azimuth_rad), math.cos(self.azimuth_rad)
        parts = {"pitch": -(east * sa + north * ca), "yaw": east * ca - north * sa}
        plane = np.stack([parts[p] for p in self.inputs], axis=0)  # m × count
        w = at_outputs[:, None, :] * plane[None, :, :]
        return first, from_deg, w


# ---------------------------------------------------------------------------------------
# Propagation


def propagate(phi, g0, g1, c, d, off, z0, resultants, w):
    """Peak maxima and minima of every output (linear then resultants), each p_all × chunk."""
    steps, chunk = phi.shape[0], w.shape[2]
    z = np.repeat(z0[:, None], chunk, axis=1)
    ra = [a for a, _ in resultants]
    rb = [b for _, b in resultants]
    u = c[0] @ z + d[0] @ w[0] + off[0][:, None]
    umax, umin = u.copy(), u.copy()
    if resultants:
        r = np.sqrt(u[ra] ** 2 + u[rb] ** 2)
        rmax, rmin = r.copy(), r.copy()
    for k in range(steps):
        z = phi[k] @ z + g0[k] @ w[k] + g1[k] @ w[k + 1]
        u = c[k + 1] @ z + d[k + 1] @ w[k + 1] + off[k + 1][:, None]
        np.maximum(umax, u, out=umax)
        np.minimum(umin, u, out=umin)
        if resultants:
            r = np.sqrt(u[ra] ** 2 + u[rb] ** 2)
            np.maximum(rmax, r, out=rmax)
            np.minimum(rmin, r, out=rmin)
    if resultants:
        umax, umin = np.vstack([umax, rmax]), np.vstack([umin, rmin])
    return umax, umin


def blas_name():
    try:
        cfg = np.show_config(mode="dicts")
        return cfg["Build Dependencies"]["blas"]["name"]
    except Exception:  # older numpy: no dict form
        return "unknown"


def write_profile(path, grid_m, speed_mps, from_deg):
    """One profile as windload's east/north wind CSV, numbers in shortest round-trip form."""
    d = math.radians(from_deg)
    east, north = -math.sin(d), -math.cos(d)
    with open(path, "w") as f:
        f.write(f"# source: peer_numpy wind 0 (jet + gust from {from_deg!r} deg)\n")
        f.write("altitude_m,u_mps,v_mps\n")
        for h, s in zip(grid_m, speed_mps):
            f.write(f"{float(h)!r},{float(s * east)!r},{float(s * north)!r}\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("config")
    ap.add_argument("--winds", type=int, required=True)
    ap.add_argument("--seed", type=int, default=None, help="default: the config's winds.seed")
    ap.add_argument("--chunk", type=int, default=4096, help="winds propagated together (bounds memory)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--check-wind", metavar="OUT.csv")
    args = ap.parse_args()
    cfg_path = Path(args.config)
    cfg = tomllib.loads(cfg_path.read_text())
    seed = cfg["winds"]["seed"] if args.seed is None else args.seed

    t0 = time.perf_counter()
    model, t, h, phi, g0, g1, c, d, off, z0 = build(cfg, cfg_path.parent)
    winds = Winds(cfg, model, t, seed)  # the output altitudes located on the wind grid
    setup_s = time.perf_counter() - t0

    wind_s = propagate_s = 0.0
    maxima, minima = [], []
    first = None
    done = 0
    while done < args.winds:
        count = min(args.chunk, args.winds - done)
        t1 = time.perf_counter()
        speed, from_deg, w = winds.chunk(count)
        t2 = time.perf_counter()
        umax, umin = propagate(phi, g0, g1, c, d, off, z0, model.resultants, w)
        t3 = time.perf_counter()
        wind_s += t2 - t1
        propagate_s += t3 - t2
        if first is None:
            first = (speed, float(from_deg[0]), umax[:, 0].copy(), umin[:, 0].copy())
        maxima.append(umax)
        minima.append(umin)
        del speed, w
        done += count

    n, m, p = model.n, model.m, model.p
    steps = len(t) - 1
    flop_per_wind = 2 * (n * n + 2 * n * m + p * (n + m)) * steps
    winds_per_s = args.winds / (wind_s + propagate_s)
    gflops = flop_per_wind * args.winds / propagate_s / 1e9
    if args.check_wind:
        write_profile(args.check_wind, winds.grid_m, first[0], first[1])
    if args.json:
        doc = {
            "config": str(cfg_path), "winds": args.winds, "seed": seed, "chunk": args.chunk,
            "n": n, "m": m, "p": p, "p_derived": len(model.resultants), "steps": steps,
            "blas": blas_name(), "blas_threads": 1, "numpy": np.__version__,
            "setup_s": setup_s, "wind_s": wind_s, "propagate_s": propagate_s,
            "winds_per_s": winds_per_s, "flop_per_wind": flop_per_wind,
            "mflop_per_wind": flop_per_wind / 1e6, "gflop_per_s": gflops,
        }
        if args.check_wind:
            doc["check_wind"] = {
                "file": args.check_wind,
                "peaks": [{"quantity": q, "station_m": s, "max": float(a), "min": float(b)}
                          for (q, s), a, b in zip(model.outputs, first[2], first[3])],
            }
        print(json.dumps(doc, indent=1))
    else:
        print(f"peer (numpy, 1 BLAS thread): {args.winds} winds, {winds_per_s:.0f} winds/s "
              f"(setup {setup_s:.2f} s, winds {wind_s:.2f} s, propagation {propagate_s:.2f} s), "
              f"{flop_per_wind / 1e6:.1f} MFLOP per wind, {gflops:.2f} GFLOP/s")


if __name__ == "__main__":
    main()
