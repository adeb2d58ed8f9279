#!/usr/bin/env python3
"""Generate configs/flex_two_plane: an ILLUSTRATIVE flexible two-plane vehicle (not flight data).

Per plane (pitch, then yaw): the rigid body of configs/saturn_v_rigid (attitude rate,
attitude, drift rate), four free-free bending modes (q_k, q_k_dot) and a first-order
actuator lag on the gimbal angle: 12 states per plane, 24 in all; one wind input per plane;
outputs: both flow angles, both gimbal angles and the bending moment at 50 stations in each
plane (104). The modal data are made up around the reference rigid-body tables
(configs/saturn_v_rigid/coefficients.csv, stations.csv); the equations and the modal data
table are in configs/flex_two_plane/README.md, which this script also writes.

Run from anywhere, with the standard library only:

    python3 scripts/make_flex_two_plane.py

It rewrites, deterministically:
    configs/flex_two_plane.toml
    configs/w2.toml                          the benchmark W2 on this vehicle
    configs/flex_two_plane/model.csv         t_s, matrix, row, col, value
    configs/flex_two_plane/trajectory.csv    t_s, altitude_m
    configs/flex_two_plane/modal_data.csv    the modal data per reference time and mode
    configs/flex_two_plane/README.md
    configs/winds/jet_gust_crosswind.csv     a test wind that loads both planes

`scripts/check_flex_two_plane.py` (numpy) checks the closed loop's eigenvalues.
"""

import csv
import math
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REFERENCE = os.path.join(ROOT, "configs", "saturn_v_rigid")
OUT = os.path.join(ROOT, "configs", "flex_two_plane")
TOML = os.path.join(ROOT, "configs", "flex_two_plane.toml")
W2_TOML = os.path.join(ROOT, "configs", "w2.toml")

# ---------------------------------------------------------------------------------------
# Illustrative modal data (not flight data). Lengths in m from the nose.
# ---------------------------------------------------------------------------------------
LENGTH_M = 110.0                 # nose (x = 0) to the aft end (x = L), both free ends
# Load stations: 50, every 2 m from 7 m to 105 m, inside the range of the reference stations
# (5-106 m), so M_gamma and M_delta are interpolated, never extended to the free ends; aft of
# 5 m, where the reference moments are zero to the tables' precision (see the README).
N_STATIONS = 50
STATION_FIRST_M = 7.0
STATION_STEP_M = 2.0
# Frequencies at maximum dynamic pressure (the reference row with the largest q, 78 s) and
# damping ratios; the frequencies scale as (m_ref / m(t))^(1/4) as propellant burns.
MODES = [  # (frequency at max q, Hz; damping ratio)
    (1.1, 0.01),
    (2.4, 0.01),
    (3.9, 0.01),
    (5.6, 0.01),
]
FREQUENCY_MASS_EXPONENT = 0.25
X_GYRO_M = 95.0                  # attitude and rate sensors: sigma_k phi_k(x_g) > 0 for every mode
X_AERO_NOSE_M = 12.0             # the aerodynamic normal force is split between the nose...
X_AERO_AFT_M = 104.0             # ...and the aft flare and fins, to match K2 and C1
TAU_ACTUATOR_S = 0.05            # gimbal actuator lag
# Modal bending moment per unit q_k (mode-displacement form): M_k(x) = -kappa EI_k phi_k''(x), with
# EI_k the uniform-beam stiffness of mode k's frequency and kappa this illustrative scale, chosen so
# that the modal part is about a quarter of the mid-body peak for jet_gust_crosswind.csv (with
# kappa = 1 it is half: the rigid-body tables already carry the quasi-static load; see the README).
MODAL_MOMENT_SCALE = 0.3
CONVERGENCE_STATIONS_M = (7.0, 15.0, 35.0, 61.0, 85.0, 105.0)   # README: mode by mode

# Test wind: the jet and gust of configs/winds/jet_gust_75mps.csv blowing from this direction
# (meteorological, degrees clockwise from north): 50 degrees left of the flight azimuth, so
# that it is a headwind of cos 50 = 0.64 and a wind toward the right of sin 50 = 0.77 of it.
FLIGHT_AZIMUTH_DEG = 72.0
CROSSWIND_FROM_DEG = 22.0
WINDS = os.path.join(ROOT, "configs", "winds")

# model.csv lists at each reference time only the entries that are nonzero at that time: the
# engine reads an entry absent at one of the table's times as zero there. True writes every
# entry that is nonzero at some time at every time, zeros included (for an engine that needs
# an entry listed at one time at every time); both read as the same model.
EVERY_ENTRY_AT_EVERY_TIME = False

PLANES = ("pitch", "yaw")
N_PER_PLANE = 3 + 2 * len(MODES) + 1
SIG = 10                         # significant digits written


def fmt(v):
    """Deterministic text for a float: 10 significant digits, -0 written as 0."""
    if v == 0.0:
        return "0"
    return f"{v:.{SIG}g}"


# ---------------------------------------------------------------------------------------
# Free-free uniform beam mode shapes, normalised to +1 at the nose.
# ---------------------------------------------------------------------------------------
def beta_l_roots(count):
    """Roots of cos(z) cosh(z) = 1 (free-free beam), by bisection near (k + 1/2) pi."""
    roots = []
    for k in range(1, count + 1):
        lo, hi = (k + 0.5) * math.pi - 0.5, (k + 0.5) * math.pi + 0.5
        f = lambda z: math.cos(z) - 1.0 / math.cosh(z)  # same roots, well scaled
        flo = f(lo)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            fm = f(mid)
            if (fm < 0) == (flo < 0):
                lo, flo = mid, fm
            else:
                hi = mid
        roots.append(0.5 * (lo + hi))
    return roots


class Shape:
    """phi(x) = (cosh bx + cos bx - s (sinh bx + sin bx)) / 2, phi(0) = 1, and derivatives."""

    def __init__(self, beta_l):
        self.beta_l = beta_l
        self.b = beta_l / LENGTH_M
        self.s = (math.cosh(beta_l) - math.cos(beta_l)) / (math.sinh(beta_l) - math.sin(beta_l))

    def phi(self, x):
        z = self.b * x
        return 0.5 * (math.cosh(z) + math.cos(z) - self.s * (math.sinh(z) + math.sin(z)))

    def slope(self, x):
        z = self.b * x
        return 0.5 * self.b * (math.sinh(z) - math.sin(z) - self.s * (math.cosh(z) + math.cos(z)))

    def curvature(self, x):
        z = self.b * x
        return 0.5 * self.b ** 2 * (math.cosh(z) - math.cos(z) - self.s * (math.sinh(z) - math.sin(z)))

    def mean_square(self):
        """(1/L) * integral of phi^2 over the length, by Simpson's rule (1/4 analytically)."""
        n = 4000
        h = LENGTH_M / n
        total = self.phi(0.0) ** 2 + self.phi(LENGTH_M) ** 2
        for i in range(1, n):
            total += (4 if i % 2 else 2) * self.phi(i * h) ** 2
        return total * h / 3.0 / LENGTH_M


SHAPES = [Shape(z) for z in beta_l_roots(len(MODES))]
STATIONS = [STATION_FIRST_M + i * STATION_STEP_M for i in range(N_STATIONS)]


# ---------------------------------------------------------------------------------------
# Reference tables
# ---------------------------------------------------------------------------------------
def read_csv(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    header = rows[0]
    return [{k: float(v) for k, v in zip(header, r)} for r in rows[1:]]


def interpolate_free_free(points, x):
    """Linear in x through (0, 0), the reference stations and (L, 0)."""
    xs = [0.0] + [p[0] for p in points] + [LENGTH_M]
    ys = [0.0] + [p[1] for p in points] + [0.0]
    for i in range(len(xs) - 1):
        if xs[i] <= x <= xs[i + 1]:
            u = (x - xs[i]) / (xs[i + 1] - xs[i])
            return ys[i] + u * (ys[i + 1] - ys[i])
    raise ValueError(f"station {x} m outside the vehicle")


def reference_moments(stations_ref, x):
    """M_gamma and M_delta (N*m/rad) at station x from the reference stations of one time."""
    return (interpolate_free_free([(s, mg) for s, mg, _ in stations_ref], x),
            interpolate_free_free([(s, md) for s, _, md in stations_ref], x))


def quasi_static_moments(modes, i):
    """The four modes' quasi-static moment (kappa = 1) per unit gamma and per unit delta at station i:
    sum_k M_k q_k with q_k = (Q_alpha_k gamma + Q_delta_k delta) / omega_k^2."""
    return (sum(md["M_unscaled"][i] * md["Q_alpha"] / md["omega"] ** 2 for md in modes),
            sum(md["M_unscaled"][i] * md["Q_delta"] / md["omega"] ** 2 for md in modes))


def load_reference():
    coefficients = read_csv(os.path.join(REFERENCE, "coefficients.csv"))
    station_rows = read_csv(os.path.join(REFERENCE, "stations.csv"))
    by_time = {}
    for r in station_rows:
        by_time.setdefault(r["t_s"], []).append((r["station_m"], r["M_gamma_Nm_per_rad"], r["M_delta_Nm_per_rad"]))
    for t in by_time:
        by_time[t].sort()
    return coefficients, by_time


# ---------------------------------------------------------------------------------------
# The model at one reference time
# ---------------------------------------------------------------------------------------
def modal_data(row, mass_ref):
    """Per mode at this time: frequency, damping, modal mass, gains, gyro slope; and geometry."""
    m, i_p, x_cg = row["mass_kg"], row["pitch_inertia_kgm2"], row["x_cg_m"]
    k2, k3, c1, c2 = row["K2"], row["K3"], row["C1"], row["C2"]
    # Centre of pressure and gimbal station implied by the rigid-body coefficients:
    # C1 = N_alpha (x_cp - x_cg) / I with N_alpha = K2 m; C2 = T_c (x_g - x_cg) / I with T_c = K3 m.
    x_cp = x_cg + c1 * i_p / (k2 * m)
    x_g = x_cg + c2 * i_p / (k3 * m)
    w_aft = (x_cp - X_AERO_NOSE_M) / (X_AERO_AFT_M - X_AERO_NOSE_M)
    w_nose = 1.0 - w_aft
    geometry = {"x_cp_m": x_cp, "x_gimbal_m": x_g, "nose_share": w_nose}
    modes = []
    for (f_ref, zeta), sh in zip(MODES, SHAPES):
        f = f_ref * (mass_ref / m) ** FREQUENCY_MASS_EXPONENT
        modal_mass = m * sh.mean_square()
        phi_aero = w_nose * sh.phi(X_AERO_NOSE_M) + w_aft * sh.phi(X_AERO_AFT_M)
        omega = 2.0 * math.pi * f
        # EI_k = mu omega_k^2 / beta_k^4: the stiffness that gives a uniform beam of mass mu per
        # length its mode k at omega_k
        stiffness = (m / LENGTH_M) * omega ** 2 / sh.b ** 4
        # the modal bending moment per unit q_k, -EI_k phi_k''(x) in the signs of the README
        moment = [-stiffness * sh.curvature(x) for x in STATIONS]
        modes.append(
            {
                "frequency_hz": f,
                "omega": omega,
                "damping_ratio": zeta,
                "modal_mass_kg": modal_mass,
                # generalised forces per unit modal mass: a lateral force F (+y) at x gives F phi(x)
                "Q_alpha": -k2 * m * phi_aero / modal_mass,
                "Q_delta": -k3 * m * sh.phi(x_g) / modal_mass,
                "sigma_gyro": sh.slope(X_GYRO_M),
                "EI": stiffness,
                "M_unscaled": moment,
                "M": [MODAL_MOMENT_SCALE * v for v in moment],
            }
        )
    return geometry, modes


def plane_entries(row, stations_ref, modes):
    """A, B, C, D entries of one plane, indices local to the plane (state 0..11, input 0)."""
    v = row["velocity_mps"]
    k1, k2, k3, c1, c2 = row["K1"], row["K2"], row["K3"], row["C1"], row["C2"]
    a0, a1, b0 = row["a0"], row["a1"], row["b0"]
    tau = TAU_ACTUATOR_S
    rate, angle, drift, act = 0, 1, 2, N_PER_PLANE - 1
    q = lambda k: 3 + 2 * k
    qd = lambda k: 4 + 2 * k
    a, b = {}, {}
    # gamma = theta - y'/V + w/V
    gamma = {angle: 1.0, drift: -1.0 / v}
    gamma_w = 1.0 / v
    # rigid body: theta'' = -C1 gamma - C2 delta; y'' = -K1 theta - K2 gamma - K3 delta
    for j, g in gamma.items():
        a[(rate, j)] = a.get((rate, j), 0.0) - c1 * g
        a[(drift, j)] = a.get((drift, j), 0.0) - k2 * g
    a[(rate, act)] = -c2
    a[(angle, rate)] = 1.0
    a[(drift, angle)] = a[(drift, angle)] - k1
    a[(drift, act)] = -k3
    b[rate] = -c1 * gamma_w
    b[drift] = -k2 * gamma_w
    # modes: q'' + 2 zeta omega q' + omega^2 q = Q_alpha gamma + Q_delta delta
    for k, md in enumerate(modes):
        w = md["omega"]
        a[(q(k), qd(k))] = 1.0
        a[(qd(k), q(k))] = -w * w
        a[(qd(k), qd(k))] = -2.0 * md["damping_ratio"] * w
        for j, g in gamma.items():
            a[(qd(k), j)] = md["Q_alpha"] * g
        a[(qd(k), act)] = md["Q_delta"]
        b[qd(k)] = md["Q_alpha"] * gamma_w
    # actuator: delta' = (a0 theta_s + a1 theta_s' + b0 gamma - delta) / tau,
    # theta_s = theta + sum sigma_k q_k, theta_s' = theta' + sum sigma_k q_k'
    a[(act, rate)] = a1 / tau
    a[(act, angle)] = a0 / tau
    for j, g in gamma.items():
        a[(act, j)] = a.get((act, j), 0.0) + b0 * g / tau
    for k, md in enumerate(modes):
        a[(act, q(k))] = a0 * md["sigma_gyro"] / tau
        a[(act, qd(k))] = a1 * md["sigma_gyro"] / tau
    a[(act, act)] = -1.0 / tau
    b[act] = b0 * gamma_w / tau

    # outputs: flow angle, gimbal angle, then the bending moment at each station in the
    # mode-displacement form  M = M_gamma gamma + M_delta delta + sum_k M_k q_k
    c, d = {}, {}
    c[(0, angle)] = 1.0
    c[(0, drift)] = -1.0 / v
    d[0] = gamma_w
    c[(1, act)] = 1.0
    for i, x in enumerate(STATIONS):
        r = 2 + i
        m_gamma, m_delta = reference_moments(stations_ref, x)
        for j, g in gamma.items():
            c[(r, j)] = m_gamma * g
        d[r] = m_gamma * gamma_w
        c[(r, act)] = m_delta
        for k, md in enumerate(modes):
            c[(r, q(k))] = md["M"][i]
    return a, b, c, d


def full_entries(row, stations_ref, modes):
    """Both planes: block-diagonal A and C; output rows ordered as in the toml."""
    a, b, c, d = plane_entries(row, stations_ref, modes)
    n = N_PER_PLANE
    out = {}
    for p in range(2):
        for (i, j), val in a.items():
            out[("A", i + p * n, j + p * n)] = val
        for i, val in b.items():
            out[("B", i + p * n, p)] = val

        def out_row(local):
            # local 0: flow angle -> 0 / 1; local 1: gimbal -> 2 / 3; stations -> 4.. / 54..
            if local == 0:
                return p
            if local == 1:
                return 2 + p
            return 4 + p * N_STATIONS + (local - 2)

        for (i, j), val in c.items():
            out[("C", out_row(i), j + p * n)] = val
        for i, val in d.items():
            out[("D", out_row(i), p)] = val
    return out


def state_names():
    names = []
    for plane in PLANES:
        rot = plane  # pitch_rate / yaw_rate, pitch_angle / yaw_angle
        names += [(f"{rot}_rate", "rad/s"), (f"{rot}_angle", "rad"), (f"drift_rate_{plane}", "m/s")]
        for k in range(1, len(MODES) + 1):
            names += [(f"q{k}_{plane}", "m"), (f"q{k}_dot_{plane}", "m/s")]
        names.append((f"control_angle_{plane}", "rad"))
    return names


def outputs():
    outs = [("angle_of_attack", "rad", None), ("sideslip_angle", "rad", None),
            ("control_angle_pitch", "rad", None), ("control_angle_yaw", "rad", None)]
    for plane in PLANES:
        outs += [(f"bending_moment_{plane}", "N*m", x) for x in STATIONS]
    return outs


# ---------------------------------------------------------------------------------------
# Writing
# ---------------------------------------------------------------------------------------
def write_text(path, text):
    with open(path, "w", newline="\n") as f:
        f.write(text)


def build():
    coefficients, stations_by_time = load_reference()
    mass_ref_row = max(coefficients, key=lambda r: r["dynamic_pressure_pa"])
    mass_ref = mass_ref_row["mass_kg"]
    times = [r["t_s"] for r in coefficients]
    per_time, per_time_modes, per_time_geometry = [], [], []
    for row in coefficients:
        geometry, modes = modal_data(row, mass_ref)
        per_time.append(full_entries(row, stations_by_time[row["t_s"]], modes))
        per_time_modes.append(modes)
        per_time_geometry.append(geometry)
    # The entries nonzero at some time (all of them written at every time, or each time's own).
    keys = sorted({k for e in per_time for k, v in e.items() if v != 0.0}, key=entry_order)
    return coefficients, times, keys, per_time, per_time_modes, per_time_geometry, mass_ref_row


def entry_order(key):
    return ({"A": 0, "B": 1, "C": 2, "D": 3}[key[0]], key[1], key[2])


def write_model(times, keys, per_time):
    lines = ["t_s,matrix,row,col,value"]
    for t, entries in zip(times, per_time):
        ts = fmt(t)
        listed = keys if EVERY_ENTRY_AT_EVERY_TIME else [k for k in keys if entries.get(k, 0.0) != 0.0]
        for key in listed:
            lines.append(f"{ts},{key[0]},{key[1]},{key[2]},{fmt(entries.get(key, 0.0))}")
    write_text(os.path.join(OUT, "model.csv"), "\n".join(lines) + "\n")
    return len(lines) - 1


def write_trajectory(coefficients):
    lines = ["t_s,altitude_m"] + [f"{fmt(r['t_s'])},{fmt(r['altitude_m'])}" for r in coefficients]
    write_text(os.path.join(OUT, "trajectory.csv"), "\n".join(lines) + "\n")


def write_modal_data(times, per_time_modes, per_time_geometry):
    lines = [
        "t_s,mode,frequency_hz,damping_ratio,modal_mass_kg,Q_alpha_mps2_per_rad,Q_delta_mps2_per_rad,"
        "gyro_slope_rad_per_m,stiffness_EI_Nm2,x_cp_m,x_gimbal_m"
    ]
    for t, modes, g in zip(times, per_time_modes, per_time_geometry):
        for k, md in enumerate(modes, start=1):
            lines.append(
                ",".join(
                    [fmt(t), str(k), fmt(md["frequency_hz"]), fmt(md["damping_ratio"]), fmt(md["modal_mass_kg"]),
                     fmt(md["Q_alpha"]), fmt(md["Q_delta"]), fmt(md["sigma_gyro"]), fmt(md["EI"]), fmt(g["x_cp_m"]),
                     fmt(g["x_gimbal_m"])]
                )
            )
    write_text(os.path.join(OUT, "modal_data.csv"), "\n".join(lines) + "\n")


def vehicle_block():
    """The [vehicle] table, shared by configs/flex_two_plane.toml and configs/w2.toml."""
    states = ",\n".join(f'    {{ name = "{n}", unit = "{u}" }}' for n, u in state_names())
    outs = []
    for q, u, x in outputs():
        if x is None:
            outs.append(f'    {{ quantity = "{q}", unit = "{u}" }}')
        else:
            outs.append(f'    {{ quantity = "{q}", unit = "{u}", station_m = {x!r} }}')
    outs = ",\n".join(outs)
    return f"""[vehicle]
model = "state_space"
matrices = "flex_two_plane/model.csv"
trajectory = "flex_two_plane/trajectory.csv"
flight_azimuth_deg = {FLIGHT_AZIMUTH_DEG!r}
# pitch: headwind positive; yaw: wind blowing toward the right of the flight direction positive
inputs = ["pitch", "yaw"]
states = [
{states},
]
outputs = [
{outs},
]
# per station sqrt(bending_moment_pitch^2 + bending_moment_yaw^2), output `bending_moment`
resultants = [{{ quantity = "bending_moment", of = ["bending_moment_pitch", "bending_moment_yaw"] }}]
"""


VEHICLE_HEADER = """# Flexible two-plane vehicle: ILLUSTRATIVE test vehicle, not flight data.
# Per plane (pitch, then yaw): the rigid body of configs/saturn_v_rigid, four bending modes
# and a gimbal actuator lag (12 states); 24 states, 2 wind inputs, 104 outputs (flow angles,
# gimbal angles, bending moments at 50 stations per plane). Pitch and yaw do not couple.
# Generated by scripts/make_flex_two_plane.py from made-up modal data on top of the reference
# rigid-body tables: edit the script, not this file. Equations, sign conventions and the
# modal data: configs/flex_two_plane/README.md.
"""


def toml_text():
    return VEHICLE_HEADER + "\n" + vehicle_block() + """
[analysis]
start_s = 10.0
end_s = 150.0
output_step_s = 0.01

[validate]
tolerance = 1e-4

# The default ensemble of configs/saturn_v_rigid.toml (illustrative numbers, not a program's
# criteria); the stochastic and measured winds come from every direction, so both planes load.
[winds]
seed = 20261213
grid_top_m = 70000.0
grid_step_m = 25.0
coverage = { taper = { length_m = 2000.0 } }

[[winds.sources]]
kind = "design_sweep"
directions = ["head", "tail", "cross_right", "cross_left"]

[[winds.sources]]
kind = "measured"
wind_db = "../wind_db"
weight = 0.2
scale = { dist = "uniform", min = 0.8, max = 1.2 }
turbulence = { sigma_mps = 1.0 }

[[winds.sources]]
kind = "stochastic"
weight = 0.8
direction_from_deg = { dist = "uniform", min = 0.0, max = 360.0 }
jet = { peak_speed_mps = { dist = "normal", mean = 45.0, std_dev = 15.0, min = 5.0, max = 110.0 }, peak_altitude_m = { dist = "uniform", min = 9000.0, max = 15000.0 }, thickness_m = { dist = "log_normal", mu = 8.0, sigma = 0.3 } }
gust = { amplitude_mps = { dist = "normal", mean = 9.0, std_dev = 2.0, min = 3.0, max = 15.0 }, length_m = { dist = "uniform", min = 60.0, max = 300.0 }, altitude_m = { dist = "uniform", min = 8000.0, max = 16000.0 } }
turbulence = { sigma_mps = 1.0 }

[run]
winds = 10000
block_size = 1024
percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865]
confidence = 0.9
envelope_window_s = 0.5
envelope_quantities = ["bending_moment_pitch", "bending_moment_yaw", "bending_moment", "angle_of_attack", "sideslip_angle"]
max_failure_fraction = 0.0
"""


def fixed6(v):
    """Six decimals as in the source profile, without a negative zero."""
    text = f"{v:.6f}"
    return "0.000000" if float(text) == 0.0 else text


def write_crosswind():
    """configs/winds/jet_gust_crosswind.csv from the in-plane jet_gust_75mps.csv."""
    with open(os.path.join(WINDS, "jet_gust_75mps.csv"), newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    assert rows[0] == ["altitude_m", "wind_mps"], rows[0]
    d = math.radians(CROSSWIND_FROM_DEG)
    lines = [
        "# Jet plus gust crosswind test wind (illustrative): the profile of jet_gust_75mps.csv (a jet",
        "# peaking at 75 m/s at 12 km plus a 9 m/s 1-cosine gust 300 m long centred on the peak)",
        f"# blowing from {CROSSWIND_FROM_DEG:g} deg, {FLIGHT_AZIMUTH_DEG - CROSSWIND_FROM_DEG:g} deg left of the "
        f"{FLIGHT_AZIMUTH_DEG:g} deg flight azimuth of",
        "# configs/flex_two_plane.toml: headwind 0.643 and toward the right 0.766 of the speed.",
        "# u toward the east, v toward the north, m/s. Written by scripts/make_flex_two_plane.py.",
        "altitude_m,u_mps,v_mps",
    ]
    for alt, speed in rows[1:]:
        w = float(speed)
        u, v = -w * math.sin(d), -w * math.cos(d)
        lines.append(f"{alt},{fixed6(u)},{fixed6(v)}")
    write_text(os.path.join(WINDS, "jet_gust_crosswind.csv"), "\n".join(lines) + "\n")


def nodes(shape):
    """Zeros of phi_k inside the vehicle, m from the nose (scan, then bisection)."""
    out, n = [], 2200
    xs = [LENGTH_M * i / n for i in range(n + 1)]
    for x0, x1 in zip(xs[:-1], xs[1:]):
        if (shape.phi(x0) < 0) != (shape.phi(x1) < 0):
            lo, hi = x0, x1
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if (shape.phi(mid) < 0) == (shape.phi(lo) < 0):
                    lo = mid
                else:
                    hi = mid
            out.append(0.5 * (lo + hi))
    return out


def span(values):
    """`a-b` to one decimal, or `a at every time` when both read the same."""
    lo, hi = f"{min(values):.1f}", f"{max(values):.1f}"
    return f"{lo} m at every time" if lo == hi else f"{lo}-{hi} m"


def readme_text(coefficients, times, keys, per_time, per_time_modes, per_time_geometry, ref_row):
    at = {t: i for i, t in enumerate(times)}
    i10, i150, iref = at[10.0], at[150.0], at[ref_row["t_s"]]
    rows = []
    for k, ((f_ref, zeta), sh) in enumerate(zip(MODES, SHAPES)):
        m10, mref, m150 = per_time_modes[i10][k], per_time_modes[iref][k], per_time_modes[i150][k]
        rows.append(
            f"| {k + 1} | {sh.beta_l:.4f} | {', '.join(f'{x:.1f}' for x in nodes(sh))} | "
            f"{m10['frequency_hz']:.2f} / {mref['frequency_hz']:.2f} / {m150['frequency_hz']:.2f} | {zeta:g} | "
            f"{sh.mean_square():.4f} | {sh.phi(X_AERO_NOSE_M):+.3f} | {sh.phi(X_AERO_AFT_M):+.3f} | "
            f"{sh.phi(per_time_geometry[iref]['x_gimbal_m']):+.3f} | {sh.slope(X_GYRO_M):+.4f} | "
            f"{mref['Q_alpha']:+.2f} | {mref['Q_delta']:+.2f} | {mref['EI']:.3g} |"
        )
    table = "\n".join(rows)
    x_cp = [g["x_cp_m"] for t, g in zip(times, per_time_geometry) if 10.0 <= t <= 150.0]
    share = [g["nose_share"] for t, g in zip(times, per_time_geometry) if 10.0 <= t <= 150.0]
    x_g = [g["x_gimbal_m"] for g in per_time_geometry]
    t_ref = ref_row["t_s"]
    ei = [md["EI"] for md in per_time_modes[iref]]
    ei_range = f"{min(ei):.3g}-{max(ei):.3g}"
    x_g_ref = per_time_geometry[iref]["x_gimbal_m"]
    _, stations_by_time = load_reference()
    # the quasi-static modal moments (kappa = 1) against the reference M_gamma, M_delta
    ratios_g, ratios_d, wrong_sign = [], [], 0
    for t, modes in zip(times, per_time_modes):
        if not 10.0 <= t <= 150.0:
            continue
        for i, x in enumerate(STATIONS):
            if not 10.0 <= x <= 100.0:
                continue
            mg, md_ = reference_moments(stations_by_time[t], x)
            qg, qd = quasi_static_moments(modes, i)
            for q_, m_, out in ((qg, mg, ratios_g), (qd, md_, ratios_d)):
                out.append(q_ / m_)
                wrong_sign += q_ * m_ <= 0.0
    qs_gamma = f"{min(ratios_g):.2f}-{max(ratios_g):.2f}"
    qs_delta = f"{min(ratios_d):.2f}-{max(ratios_d):.2f}"
    sign_note = "" if wrong_sign == 0 else f" except {wrong_sign} station-times"
    lines = []
    for x in CONVERGENCE_STATIONS_M:
        i = STATIONS.index(x)
        mg, md_ = reference_moments(stations_by_time[t_ref], x)
        modes = per_time_modes[iref]
        per_g = [md["M_unscaled"][i] * md["Q_alpha"] / md["omega"] ** 2 / mg for md in modes]
        per_d = [md["M_unscaled"][i] * md["Q_delta"] / md["omega"] ** 2 / md_ for md in modes]
        lines.append(
            f"| {x:g} m | {' / '.join(f'{v:+.2f}' for v in per_g)} | {sum(per_g):+.2f} | "
            f"{' / '.join(f'{v:+.2f}' for v in per_d)} | {sum(per_d):+.2f} |"
        )
    convergence_table = "\n".join(lines)
    ref_first = stations_by_time[t_ref][0]
    mg5 = ref_first[1]
    mg5_share = abs(mg5) / max(abs(r[1]) for r in stations_by_time[t_ref])
    n_rows = sum(1 for e in per_time for k in keys if EVERY_ENTRY_AT_EVERY_TIME or e.get(k, 0.0) != 0.0)
    if EVERY_ENTRY_AT_EVERY_TIME:
        table_format = (
            f"`model.csv` lists, at each of the {len(times)} reference times, every entry of A, B, C, D that is\n"
            f"nonzero at some reference time, zeros included ({len(keys)} entries, {n_rows} rows), so the table\n"
            "reads with an engine that requires every listed entry at every time; entries never listed\n"
            "are zero. Each entry is linear in time between rows."
        )
    else:
        table_format = (
            f"`model.csv` lists, at each of the {len(times)} reference times, the entries of A, B, C, D that are\n"
            f"nonzero at that time ({len(keys)} entries nonzero at some time, {n_rows} rows). An entry absent at\n"
            "one of these times is zero there, one never listed is zero throughout, and each entry is\n"
            "linear in time between the table's times."
        )
    return f"""# flex_two_plane: an illustrative flexible vehicle in pitch and yaw

**Illustrative test data, not flight data.** The rigid body is the reference vehicle of
`configs/saturn_v_rigid/` (coefficients and bending-moment tables unchanged); the bending modes,
the sensor station, the actuator and the aerodynamic load split are made up, chosen to be of a
plausible size for a Saturn V-class vehicle. Everything here is written by
`scripts/make_flex_two_plane.py` (standard library only; edit the script and rerun it, do not
edit the files), which also writes `configs/flex_two_plane.toml` and the test wind
`configs/winds/jet_gust_crosswind.csv`. `scripts/check_flex_two_plane.py` (numpy) checks the
closed-loop eigenvalues at every table time.

| file | contents |
| --- | --- |
| `model.csv` | `t_s, matrix, row, col, value`: A (24×24), B (24×2), C (104×24), D (104×2) every 2 s from 0 to 160 s |
| `trajectory.csv` | `t_s, altitude_m`, the reference trajectory of `saturn_v_rigid/coefficients.csv` |
| `modal_data.csv` | per reference time and mode: frequency, damping, modal mass, the modal gains, the gyro slope, the stiffness EI_k, the centre of pressure and gimbal station |

## States, inputs, outputs

Per plane 12 states, pitch first (0-11), then yaw (12-23), in the same order:
attitude rate (rad/s), attitude (rad), drift rate (m/s), then `q_k` (m) and `q_k_dot` (m/s)
for modes 1-4, then the gimbal angle δ (rad), the actuator's state. Inputs: the pitch-plane and
the yaw-plane wind (m/s). Outputs (104): `angle_of_attack`, `sideslip_angle` (rad),
`control_angle_pitch`, `control_angle_yaw` (the gimbal angles, rad), then
`bending_moment_pitch` and `bending_moment_yaw` (N*m) at {N_STATIONS} stations each,
x = {STATIONS[0]:g}, {STATIONS[1]:g}, ..., {STATIONS[-1]:g} m from the nose (every {STATION_STEP_M:g} m of the L = {LENGTH_M:g} m vehicle,
inside the range of the reference stations: [Load stations](#load-stations)). A and C are
block-diagonal by plane (an axisymmetric vehicle without roll), and the yaw block is the pitch
block.

## Sign conventions

Pitch plane: y is the lateral axis in the pitch plane, oriented so that the pitch wind w
(positive for a headwind) moves the air along −y relative to the vehicle. The attitude θ is
positive when it turns the nose toward −y; a rigid point at x moves by y_cg + (x − x_cg)·θ. An
aerodynamic force along −y ahead of the centre of gravity gives θ'' > 0 (C1 < 0 here), and
δ > 0 gives a thrust force along −y at the gimbal (K3, C2 > 0). The elastic deflection is
v(x, t) = Σ φ_k(x)·q_k along +y, so the local attitude is θ + Σ φ_k'(x)·q_k. The bending
moment at x is the moment of the forces along −y acting on the part of the vehicle forward of
x (lever x − ξ): the sign of the reference tables, where M_γ, M_δ > 0.

Yaw plane: the same with the yaw wind (positive toward the right of the flight direction, as
the engine projects it) in place of the headwind: the lateral axis z points left, the yaw
attitude ψ is positive nose right, the sideslip angle ψ − z'/V + w_yaw/V is positive when the
nose is right of the air-relative velocity, δ_yaw > 0 pushes the tail toward the right, and
`bending_moment_yaw` is positive for the loads that a wind toward the right produces. The
resultant √(M_pitch² + M_yaw²) does not depend on these choices.

## Equations (per plane; the yaw plane reads ψ, z, w_yaw for θ, y, w)

    γ    = θ − y'/V + w/V                                    (flow angle)
    θ''  = −C1·γ − C2·δ
    y''  = −K1·θ − K2·γ − K3·δ
    q_k'' + 2ζ_k ω_k q_k' + ω_k² q_k = Q_αk·γ + Q_δk·δ        (k = 1..4)
    θ_s  = θ + Σ σ_k q_k,   θ_s' = θ' + Σ σ_k q_k'            (sensed attitude and rate)
    δ'   = (a0·θ_s + a1·θ_s' + b0·γ − δ) / τ_a                (actuator lag, τ_a = {TAU_ACTUATOR_S:g} s)
    M(x) = M_γ(x)·γ + M_δ(x)·δ + Σ M_k(x)·q_k                 (mode displacement)

K1..K3, C1, C2, a0, a1, b0 and V are the reference coefficients; without the modes and with
τ_a → 0 this is the rigid-body model of `configs/saturn_v_rigid.toml`. The modes do not enter
the rigid-body equations: free-free modes are orthogonal to the rigid-body motion, and the
aerodynamic forces are taken on the rigid flow angle γ alone (no elastic angle of attack), so
the modes reach the rigid body only through the sensed attitude and the gimbal.

The loads are in the mode-displacement form: the rigid-body loads of the reference tables
(aerodynamic force and gimbal force with the rigid-body inertia relief, M_γ and M_δ) plus, for
each mode, its modal bending moment per unit modal coordinate times q_k:

    M_k(x, t) = −κ·EI_k(t)·φ_k''(x),     EI_k = μ·ω_k²/β_k⁴,     κ = {MODAL_MOMENT_SCALE:g}

−EI·v'' is the bending moment in the signs above (a force along +y at the nose of a beam held
at the tail bends it to v'' > 0 and gives M < 0). EI_k is the bending stiffness with which the
uniform beam of mass μ per length (below) has its mode k at ω_k (ω_k² = EI·β_k⁴/μ); the
frequencies here are made up, not those of one uniform beam, so each mode has its own
({ei_range} N·m² at {t_ref:g} s, column `stiffness_EI_Nm2` of `modal_data.csv`). κ is an
illustrative scale (next section). The modal moment is that of the elastic curvature alone: no
q_k' or q_k'' term. So the rows of C read θ, y' (through γ), δ and the q_k, and those of D the
wind (through γ): M_γ/V.

### What the scale stands for, and the limits of this form

This form adds the modes' whole moment, quasi-static part included, to rigid-body tables that
already carry the whole quasi-static load. A mode that follows its load slowly,
q_k = (Q_αk·γ + Q_δk·δ)/ω_k², adds Σ M_k q_k, the four modes' picture of the rigid load
(at κ = 1, {qs_gamma} times M_γ and {qs_delta} times M_δ at the stations in 10-100 m and
the times in 10-150 s): counted a second time. With κ = 1 (the stiffness that
goes with the frequencies) the modal part is about half of the peak bending moment at every
mid-body station for `configs/winds/jet_gust_crosswind.csv`, and the peak about twice the
rigid-body one; κ = {MODAL_MOMENT_SCALE:g} brings the modal part to about a quarter. Measured with `windload simulate`
on that wind, the model as written against the same model with M_k = 0 (both planes alike):

| station | peak of M (pitch / yaw, N·m) | modal part at the peak | peak above the rigid-body peak | dynamic part, largest, of the peak |
| --- | --- | --- | --- | --- |
| 7 m | 6.61e5 / 7.88e5 | 0.30 | 37 % | 0.07 |
| 15 m | 3.43e6 / 4.08e6 | 0.31 | 41 % | 0.05 |
| 35 m | 2.42e7 / 2.88e7 | 0.24 | 30 % | 0.03 |
| 61 m (largest peak) | 4.03e7 / 4.81e7 | 0.22 | 27 % | 0.02 |
| 85 m | 3.40e7 / 4.05e7 | 0.22 | 29 % | 0.01 |
| 105 m | 4.36e6 / 5.20e6 | 0.16 | 18 % | 0.005 |

(modal part: Σ M_k q_k over M at the time of the peak, 0.22-0.24 at 35-85 m; dynamic part:
Σ M_k (q_k − q_k,qs) with the quasi-static q_k,qs above.) Almost all of the modal part is
quasi-static: the vehicle climbs through the 300 m gust in about 0.8 s, slowly for the 1-6 Hz modes. So the size
of the modal part is set by κ, not by the flexible vehicle's dynamic amplification, and the
loads are an illustration for the engine, not a loads analysis. A consistent model takes
either the mode-acceleration (force-summation) form, M = M_γ·γ + M_δ·δ + Σ J_k·q_k'' with
J_k(x) = ∫₀ˣ μ φ_k(ξ)(x − ξ) dξ = μ φ_k''/β⁴ (the rigid tables carry the quasi-static load and
the modes add only their dynamic part; near the nose its moments are a near-cancellation of
large terms, sensitive to the wind's small-scale structure), or mode displacement alone,
M = Σ M_k·q_k with κ = 1 and no rigid-body tables, with enough modes.

Mode displacement converges more slowly in the number of modes than mode acceleration: the
modes carry the quasi-static load themselves, and the series of a load's modal moments
converges as slowly as the load's expansion in the shapes, slowest for concentrated forces
(the gimbal force at {x_g_ref:.0f} m, the aerodynamic forces at {X_AERO_NOSE_M:g} and {X_AERO_AFT_M:g} m), where mode
acceleration needs the modes only for the dynamic part. The quasi-static modal moments mode by
mode at {t_ref:g} s (κ = 1), relative to the reference M_γ and M_δ at the station:

| station | per unit γ: modes 1 / 2 / 3 / 4 | sum | per unit δ: modes 1 / 2 / 3 / 4 | sum |
| --- | --- | --- | --- | --- |
{convergence_table}

Near the nose the terms do not fall with k and alternate in sign: four modes do not resolve
the loads there.

### Load stations

{N_STATIONS} stations every {STATION_STEP_M:g} m from {STATIONS[0]:g} m to {STATIONS[-1]:g} m, all inside the range of the reference
stations (5-106 m), so M_γ and M_δ are interpolated between reference stations, never extended
to the free ends, where the tables say nothing. A station at 5 m, the first reference station,
was measured and left out: there the reference moments are zero to the tables' precision
(M_γ(5 m) = {mg5:.3g} N·m/rad at {t_ref:g} s, {mg5_share:.1g} of its largest value and of the other sign), so the
moment at 5 m is the four modes' sum alone, a cancellation (for `jet_gust_crosswind.csv` each
mode's moment there peaks at 1.2e5-2.6e5 N·m, their sum at 9.5e4 N·m), and its difference from
the reference integrator for the wind as given, held linearly between output times, was 2.0e-4
of its peak, above the tolerance of 1e-4 (7 m: 5.2e-5). The moment at a free end is zero.

The stations nearest the nose are the most sensitive to a wind's structure finer than the
output step: for `jet_gust_crosswind.csv` every output is within 5.2e-5 of its peak (`windload
validate`, at 7 m), but on member 600 of this config's ensemble (a measured profile with
1 m/s of turbulence) the difference for the wind as given is 6.4e-4 of the peak at 7 m, against
1.4e-4 (of the pitch rate's peak) for `configs/saturn_v_rigid.toml` on the same member, and the
engine's accuracy check warns; a smaller `analysis.output_step_s` reduces it as its square.

## Modal data

Mode shapes: those of a free-free uniform beam of length L, normalised to +1 at the nose,
φ_k(x) = ½[cosh βx + cos βx − s_k(sinh βx + sin βx)], β = β_k L / L,
s_k = (cosh β_k L − cos β_k L)/(sinh β_k L − sin β_k L), with cos β_k L · cosh β_k L = 1.
The mass per length is taken uniform, μ = m(t)/L, for the modal masses m_k = ∫ μ φ_k² dx and
for the stiffnesses EI_k. Frequencies are set at maximum dynamic
pressure ({t_ref:g} s, m = {ref_row['mass_kg']:.4g} kg) and rise as propellant burns,
f_k(t) = f_k({t_ref:g} s)·(m({t_ref:g} s)/m(t))^{FREQUENCY_MASS_EXPONENT:g}.

Generalised forces per unit modal mass (a lateral force F along +y at x does work F·φ_k(x)):
the aerodynamic normal force N_α·γ, N_α = K2·m, acts along −y, split between the nose
(x = {X_AERO_NOSE_M:g} m) and the aft flare and fins (x = {X_AERO_AFT_M:g} m) so that its centre is the centre of
pressure x_cp = x_cg + C1·I/(K2·m) of the reference coefficients ({span(x_cp)} in
10-150 s; nose share {min(share):.2f}-{max(share):.2f}); the gimbal force K3·m·δ acts along −y at
x_g = x_cg + C2·I/(K3·m) ({span(x_g)}):

    Q_αk = −K2·m·[w_nose φ_k({X_AERO_NOSE_M:g}) + w_aft φ_k({X_AERO_AFT_M:g})] / m_k,     Q_δk = −K3·m·φ_k(x_g) / m_k

The attitude and rate sensors sit at x = {X_GYRO_M:g} m, near the aft end, where the slope
σ_k = φ_k'({X_GYRO_M:g} m) of every mode has the sign of φ_k at the gimbal (σ_k·φ_k(x_g) > 0 for
k = 1-4): the rate feedback through the gimbal force then damps each mode. Sensors in the
forward half (e.g. an instrument unit near 27 m) see the slope of mode 1 with the other sign
and drive it unstable; this model has no bending filter.

| mode | β_k L | nodes (m) | f at 10 / {t_ref:g} / 150 s (Hz) | ζ_k | m_k/m | φ_k({X_AERO_NOSE_M:g} m) | φ_k({X_AERO_AFT_M:g} m) | φ_k(x_g) | σ_k (rad/m) | Q_αk at {t_ref:g} s (m/s² per rad) | Q_δk at {t_ref:g} s (m/s² per rad) | EI_k at {t_ref:g} s (N·m²) |
| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |
{table}

(q_k is in m of nose deflection, so Q is in m/s² per rad and M_k in N·m per m.) `modal_data.csv`
has these at every reference time.

Station load coefficients: M_γ(x, t) and M_δ(x, t) are linear in x between the 12 reference
stations of `saturn_v_rigid/stations.csv` at the same reference time; M_k(x, t) follows from
the shapes as above.

## Closed loop

Frozen at each table time in 10-150 s (`scripts/check_flex_two_plane.py`), every oscillatory
eigenvalue is damped: the rigid-body attitude mode and the four bending modes (mode 1 gets
about 0.08-0.16 of critical damping from the rate feedback through the gimbal, modes 2-4
0.015-0.08). The only eigenvalue with a positive real part is, per plane, the slow drift
divergence of the reference rigid-body vehicle (attitude control without drift feedback):
at most 0.032 1/s at 72 s, against 0.029 1/s for `configs/saturn_v_rigid.toml` (the difference is
the quasi-static bending slope that the sensor adds to the attitude it reports). The form of the
loads does not change A.

## Table format

{table_format}

## What the model leaves out

No aeroelastic terms (the elastic slope and velocity do not change the flow angle), no
unsteady aerodynamics, no engine inertia (tail-wags-dog), slosh or bending filter; one
sensor station for attitude and rate; the mode shapes and the mass distribution used for the
modes are those of a uniform beam, while the reference vehicle's centre of gravity and pitch
inertia are not those of a uniform beam; only four modes, in a form that needs many (above).
The check that the conventions agree: the quasi-static modal moments at κ = 1, the four modes'
picture of the rigid loads, have the sign of the reference M_γ and M_δ at every station from
10 to 100 m and every time in 10-150 s{sign_note}, and their size within a factor of {qs_gamma} for
M_γ and {qs_delta} for M_δ (the mass distribution of a uniform beam is not the reference vehicle's).
"""


def w2_text():
    """The flexible-vehicle benchmark W2: this vehicle with W1's window, grid and winds."""
    return VEHICLE_HEADER + """# Benchmark workload W2 (scripts/bench.sh 2 100000 configs/w2.toml): the reference workload
# W1's window, output grid, winds and run (configs/w1.toml) on this vehicle, with envelopes on
# every bending moment (both planes and their resultant) and both flow angles.

""" + vehicle_block() + """
[analysis]
start_s = 10.0
end_s = 150.0
output_step_s = 0.02

[validate]
tolerance = 1e-4

[winds]
seed = 1
grid_top_m = 70000.0
grid_step_m = 25.0

[[winds.sources]]
kind = "stochastic"
weight = 1.0
direction_from_deg = { dist = "uniform", min = 0.0, max = 360.0 }
jet = { peak_speed_mps = { dist = "normal", mean = 45.0, std_dev = 15.0, min = 5.0, max = 110.0 }, peak_altitude_m = { dist = "uniform", min = 9000.0, max = 15000.0 }, thickness_m = { dist = "log_normal", mu = 8.0, sigma = 0.3 } }
gust = { shape = "one_minus_cosine", amplitude_mps = { dist = "normal", mean = 9.0, std_dev = 2.0, min = 3.0, max = 15.0 }, length_m = { dist = "uniform", min = 60.0, max = 300.0 }, altitude_m = { dist = "uniform", min = 8000.0, max = 16000.0 } }
turbulence = { sigma_mps = 1.0 }

[run]
winds = 100000
block_size = 1024
envelope_window_s = 0.5
envelope_quantities = ["bending_moment_pitch", "bending_moment_yaw", "bending_moment", "angle_of_attack", "sideslip_angle"]
"""


def main():
    os.makedirs(OUT, exist_ok=True)
    coefficients, times, keys, per_time, per_time_modes, per_time_geometry, ref_row = build()
    rows = write_model(times, keys, per_time)
    write_trajectory(coefficients)
    write_modal_data(times, per_time_modes, per_time_geometry)
    write_text(TOML, toml_text())
    write_text(W2_TOML, w2_text())
    write_crosswind()
    write_text(os.path.join(OUT, "README.md"),
               readme_text(coefficients, times, keys, per_time, per_time_modes, per_time_geometry, ref_row))
    print(f"model.csv: {rows} rows ({len(keys)} entries nonzero at some time, {len(times)} times)")


if __name__ == "__main__":
    main()
