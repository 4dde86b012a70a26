#!/usr/bin/env python3
"""Comparison harness of issue 5: the same job in the engine, SciPy and SUNDIALS CVODE.

The job: default face-gear parameters (tests/data/params/default.json, embedded below),
docs/model.md's explicit dimensionless system with the dead-zone mesh, omega_h = 1.22 (period 2),
300 transient + 200 recorded periods from the static equilibrium, Poincare points x(kT),
k = 300..500.

Error of a run: max over the recorded section points and the 12 states of |x - x_ref|, divided by
the attractor's extent (the largest range of any state over the recorded window), where x_ref is
the engine's DP5 at rtol 1e-12, atol 1e-14.

Every external method is run at a ladder of tolerances; the table reports each rung's error and
time, and the summary picks, per method, the cheapest run whose error is at most TARGET (1e-6)
-- the "equal Poincare error" comparison. SciPy is slow: it is timed on SCIPY_PERIODS periods
(default 20) started from the reference state x(300T), its error measured on those sections,
and its time scaled to 500 periods (said so in the table).

Usage: compare.py ENGINE_EXAMPLE CVODE_BINARY WORKDIR
"""
import math
import os
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

OMEGA = 1.22
TRANSIENT, RECORD = 300, 200
TARGET = 1e-6
SCIPY_PERIODS = int(os.environ.get("SCIPY_PERIODS", "20"))
REPEATS = int(os.environ.get("REPEATS", "3"))

P = {
    "alpha_deg": 20.0, "delta_deg": 61.65870273412147,
    "mu1": 0.2094804180781916, "mu2": 0.09838440965391887,
    "kappa_y1": 0.8326222564912642, "zeta_y1": 0.02945815213086368,
    "kappa_z1": 1.298833243213172, "zeta_z1": 0.025174648302413095,
    "kappa_y2": 0.05040350176584684, "zeta_y2": 0.02780291553186121,
    "kappa_z2": 0.046809900283135794, "zeta_z2": 0.03630510356723443,
    "kappa_x2": 0.07199638279958885, "zeta_x2": 0.020201371527804466,
    "zeta_m": 0.054293647245762265,
    "eps": [0.250312182422719, 0.0968033301340082, 0.037096652299226464,
            0.01278231212318116, 0.004758035979243692],
    "theta_k": [2.5307890427815423, 5.3484537193548904, 0.6346067029106803,
                6.148944936190503, 1.4310747384032265],
    "f1m": 0.44610928915393944,
    "e_bar": [0.5751463380206803, 0.1488055406809709],
    "theta_e": [0.8188919414466159, 2.5792833006377487],
    "b": 2.893238129686217,
}


class Model:
    """docs/model.md's explicit dimensionless system, paper torque arm, dead-zone mesh."""

    def __init__(self, p, omega):
        a, d = math.radians(p["alpha_deg"]), math.radians(p["delta_deg"])
        p1, p2, p3, p4 = math.sin(a), math.cos(a), math.cos(d), math.sin(d)
        self.c_rot = p2  # paper: c_t = 1
        mu1, mu2 = p["mu1"], p["mu2"]
        self.kappa = [p["kappa_y1"], p["kappa_z1"], p["kappa_y2"], p["kappa_z2"], p["kappa_x2"]]
        self.two_zeta = [2 * p[k] for k in ("zeta_y1", "zeta_z1", "zeta_y2", "zeta_z2", "zeta_x2")]
        self.couple = [p2 * mu1, p1 * mu1, -p2 * mu2, -p1 * p4 * mu2, -p1 * p3 * mu2]
        self.weight = [p2, p1, -p2, -p1 * p4, -p1 * p3]
        self.g_total = self.c_rot + mu1 + mu2
        self.two_zeta_m = 2 * p["zeta_m"]
        self.b, self.omega, self.f1m = p["b"], omega, p["f1m"]
        self.k_cos = [e * math.cos(t) for e, t in zip(p["eps"], p["theta_k"])]
        self.k_sin = [e * math.sin(t) for e, t in zip(p["eps"], p["theta_k"])]
        amp = [omega ** 2 * (i + 1) ** 2 * e for i, e in enumerate(p["e_bar"])]
        self.e_cos = [a_ * math.cos(t) for a_, t in zip(amp, p["theta_e"])]
        self.e_sin = [a_ * math.sin(t) for a_, t in zip(amp, p["theta_e"])]
        self.period = 2 * math.pi / omega

    def static_equilibrium(self):
        g = self.f1m / self.c_rot
        x = np.zeros(12)
        for s in range(5):
            x[s] = -self.couple[s] * g / self.kappa[s]
        x[5] = self.b + g
        return x

    def rhs(self, t, x):
        w = self.omega
        kap, force = 1.0, self.f1m
        for i in range(5):
            ph = (i + 1) * w * t
            c, s = math.cos(ph), math.sin(ph)
            kap += self.k_cos[i] * c - self.k_sin[i] * s
            if i < len(self.e_cos):
                force += self.e_cos[i] * c - self.e_sin[i] * s
        lam = x[5]
        g = lam - self.b if lam > self.b else (lam + self.b if lam < -self.b else 0.0)
        mesh = self.two_zeta_m * x[11] + kap * g
        acc = force - self.g_total * mesh
        dx = np.empty(12)
        for s in range(5):
            spring = self.two_zeta[s] * x[6 + s] + self.kappa[s] * x[s]
            dx[s] = x[6 + s]
            dx[6 + s] = -spring - self.couple[s] * mesh
            acc -= self.weight[s] * spring
        dx[5] = x[11]
        dx[11] = acc
        return dx

    def jac(self, t, x):
        w = self.omega
        kap = 1.0 + sum(self.k_cos[i] * math.cos((i + 1) * w * t) - self.k_sin[i] * math.sin((i + 1) * w * t)
                        for i in range(5))
        g_lam = kap * (1.0 if abs(x[5]) > self.b else 0.0)
        j = np.zeros((12, 12))
        for s in range(5):
            j[s, 6 + s] = 1.0
            j[6 + s, s] = -self.kappa[s]
            j[6 + s, 6 + s] = -self.two_zeta[s]
            j[6 + s, 5] = -self.couple[s] * g_lam
            j[6 + s, 11] = -self.couple[s] * self.two_zeta_m
            j[11, s] = -self.weight[s] * self.kappa[s]
            j[11, 6 + s] = -self.weight[s] * self.two_zeta[s]
        j[5, 11] = 1.0
        j[11, 5] = -self.g_total * g_lam
        j[11, 11] = -self.g_total * self.two_zeta_m
        return j

    def coeff_file(self, path, x0):
        vals = (self.kappa + self.two_zeta + self.couple + self.weight
                + [self.g_total, self.two_zeta_m, self.b, self.omega, self.f1m]
                + self.k_cos + self.k_sin + [len(self.e_cos)] + self.e_cos + self.e_sin + list(x0))
        with open(path, "w") as f:
            f.write(" ".join(repr(float(v)) for v in vals) + "\n")


def parse_run(text):
    lines = text.strip().splitlines()
    head = lines[0].split()
    info = {head[i]: float(head[i + 1]) for i in range(0, len(head) - 1, 2)}
    rest = lines[1:]
    extent = None
    if rest and rest[0].startswith("extent"):
        extent = np.array([float(v) for v in rest[0].split()[1:]])
        rest = rest[1:]
    pts = np.array([[float(v) for v in l.split()] for l in rest])
    return info, extent, pts


def engine(example, method, tol, work, job=False):
    out = os.path.join(work, f"engine-{method}-{tol}.txt")
    cmd = [example, method, str(tol), out, str(REPEATS)] + (["--job"] if job else [])
    subprocess.run(cmd, check=True)
    with open(out) as f:
        return parse_run(f.read())


def cvode(binary, model, x0, rtol, atol, work):
    cf = os.path.join(work, "coeffs.txt")
    model.coeff_file(cf, x0)
    r = subprocess.run([binary, cf, str(rtol), str(atol), "0", str(TRANSIENT + RECORD), str(REPEATS)],
                       check=True, capture_output=True, text=True)
    info, _, pts = parse_run(r.stdout)
    return info, pts[TRANSIENT:]


def scipy_run(model, x_start, method, rtol, atol, periods):
    """solve_ivp once per period with exact t_span ends (section times are integration ends)."""
    x = np.array(x_start, dtype=float)
    pts = [x.copy()]
    nfev = 0
    kw = {"jac": model.jac} if method in ("BDF", "LSODA", "Radau") else {}
    t0 = time.perf_counter()
    for k in range(periods):
        ta, tb = (TRANSIENT + k) * model.period, (TRANSIENT + k + 1) * model.period
        sol = solve_ivp(model.rhs, (ta, tb), x, method=method, rtol=rtol, atol=atol, **kw)
        if not sol.success:
            raise RuntimeError(f"{method} rtol {rtol}: {sol.message}")
        x = sol.y[:, -1].copy()
        nfev += sol.nfev
        pts.append(x.copy())
    return time.perf_counter() - t0, np.array(pts), nfev


def err_of(pts, ref_pts, scale):
    n = min(len(pts), len(ref_pts))
    return float(np.max(np.abs(pts[:n] - ref_pts[:n])) / scale)


def main():
    example, cvode_bin, work = sys.argv[1], sys.argv[2], sys.argv[3]
    os.makedirs(work, exist_ok=True)
    model = Model(P, OMEGA)
    x0 = model.static_equilibrium()
    rows = []  # (implementation, setting, error, time for 500 periods, note)

    _, extent, ref = engine(example, "dp5", 1e-12, work)
    scale = float(np.max(extent))
    print(f"reference: engine DP5 rtol 1e-12 atol 1e-14; attractor extent (largest state range) {scale:.4g}",
          file=sys.stderr)

    engine_runs = [("rk4", 64), ("rk4", 80), ("rk4", 96), ("rk4", 128), ("rk4", 256), ("rk4", 512),
                   ("rk6", 22), ("rk6", 26), ("rk6", 35), ("rk8", 9), ("rk8", 11), ("rk8", 13), ("rk8", 18),
                   ("dp5", 1e-6), ("dp5", 1e-7),
                   ("dp5", 1e-8), ("dp5", 1e-9), ("gear", 1e-6), ("gear", 1e-7), ("gear", 1e-8), ("gear", 1e-9),
                   ("gear", 1e-10)]
    for method, tol in engine_runs:
        info, _, pts = engine(example, method, tol, work, job=True)
        setting = f"{int(tol)} steps/period" if method.startswith("rk") else f"rtol {tol:g}, atol {tol / 100:g}"
        note = f"steps {int(info['steps'])}, rhs {int(info['rhs'])}"
        if method == "gear":
            note += f", jac {int(info['jac'])}, lu {int(info['lu'])}, rejected {int(info['rejected'])}"
        note += f"; full job with analysis+LLE {info['job_s'] * 1e3:.1f} ms"
        rows.append((f"engine {method}", setting, err_of(pts, ref, scale), info["time_s"], note))

    base = os.environ.get("ENGINE_BASE")  # an older build of the example: before/after rows
    if base:
        for method, tol in (("rk4", 256), ("dp5", 1e-8), ("gear", 1e-8), ("gear", 1e-9)):
            info, _, pts = engine(base, method, tol, work, job=True)
            setting = f"{int(tol)} steps/period" if method == "rk4" else f"rtol {tol:g}, atol {tol / 100:g}"
            rows.append((f"(before) engine {method}", setting, err_of(pts, ref, scale), info["time_s"],
                         f"ENGINE_BASE build; full job with analysis+LLE {info['job_s'] * 1e3:.1f} ms"))

    for rtol in (1e-7, 1e-8, 1e-9, 1e-10, 1e-11):
        atol = rtol / 100
        info, pts = cvode(cvode_bin, model, x0, rtol, atol, work)
        rows.append(("CVODE BDF (dense, analytic J)", f"rtol {rtol:g}, atol {atol:g}", err_of(pts, ref, scale),
                     info["time_s"], f"steps {int(info['steps'])}, rhs {int(info['rhs'])}, "
                     f"jac {int(info['jac'])}, setups {int(info['lu'])}, fails {int(info['rejected'])}"))

    x_start = ref[0]
    ladders = {"LSODA": (1e-6, 1e-7, 1e-8, 1e-9), "DOP853": (1e-6, 1e-7, 1e-8, 1e-9), "BDF": (1e-7, 1e-8, 1e-9)}
    for method, tols in ladders.items():
        for rtol in tols:
            atol = rtol / 100
            dt, pts, nfev = scipy_run(model, x_start, method, rtol, atol, SCIPY_PERIODS)
            scaled = dt * (TRANSIENT + RECORD) / SCIPY_PERIODS
            rows.append((f"SciPy {method}", f"rtol {rtol:g}, atol {atol:g}", err_of(pts, ref, scale), scaled,
                         f"timed on {SCIPY_PERIODS} periods from x(300T), x{(TRANSIENT + RECORD) / SCIPY_PERIODS:g}; "
                         f"nfev {nfev}"))
            print(f"  {method} {rtol:g}: {dt:.2f} s for {SCIPY_PERIODS} periods", file=sys.stderr)

    print("| implementation | setting | Poincaré error / extent | time, 500 periods (ms) | notes |")
    print("|---|---|---:|---:|---|")
    for impl, setting, err, t, note in rows:
        print(f"| {impl} | {setting} | {err:.1e} | {t * 1e3:.1f} | {note} |")

    def best(prefix):
        ok = [r for r in rows if r[0].startswith(prefix) and r[2] <= TARGET]
        return min(ok, key=lambda r: r[3]) if ok else None

    print(f"\nAt equal error (cheapest run with error <= {TARGET:g} of the extent):")
    picks = {k: best(k) for k in ("engine rk4", "engine rk6", "engine rk8", "engine dp5", "engine gear", "CVODE", "SciPy LSODA",
                                   "SciPy DOP853", "SciPy BDF")}
    for k, r in picks.items():
        print(f"  {k:14s}: " + ("none reached the target" if r is None else
                                f"{r[1]:28s} error {r[2]:.1e}  {r[3] * 1e3:9.1f} ms"))
    eng = [r for k, r in picks.items() if k.startswith("engine") and r]
    if eng:
        e_best = min(eng, key=lambda r: r[3])
        print(f"\n  best engine method: {e_best[0]} ({e_best[1]})")
        for target_name, ratio_goal, ours in (("SciPy LSODA", 500, e_best), ("CVODE", 5, e_best),
                                              ("CVODE", 3, picks["engine gear"])):
            other = picks[target_name]
            if other and ours:
                print(f"  {ours[0]} vs {target_name}: {other[3] / ours[3]:.1f}x faster (target >= {ratio_goal}x)")


if __name__ == "__main__":
    main()
