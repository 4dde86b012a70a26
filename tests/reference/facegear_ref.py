#!/usr/bin/env python3
"""Independent reference for the facegear engine: the 6-DOF dimensionless face-gear pair with the
exact dead zone, written from the model's equations alone (no code shared with the engine).

Integration: SciPy's DOP853 at rtol = atol = 1e-12 (set by --rtol), one solve_ivp call per smooth
piece: a terminal event on lambda = +b / -b ends each piece and the next one starts in the region
entered, so no step ever straddles the kink of g.

Variational equations: the field is linear in the state inside each region,
    x' = A(tau, r) x + c(tau, r),
so the monodromy is Phi' = A Phi and the sensitivity to omega_h is x_w' = A x_w + df/domega.
At a crossing of lambda = +-b the tangent jumps by the saltation matrix
    S = I + (f_after - f_before) n^T / (n^T f_before),
and f_after = f_before on the surface because g is continuous there (g(+-b) = 0 on both sides):
S is the identity. The script measures |f_after - f_before| at every crossing and records the
largest value in the output's provenance ("saltation_max").

Periodic orbits: Newton on P^n(x) - x (P the stroboscopic map over T = 2 pi / omega_h); branches by
pseudo-arclength continuation in (x, omega_h) with the Jacobian [Phi - I, dP/domega]. Special
points are bracketed by the sign of a test function between branch points and refined by the
Illinois secant on the arclength (each trial a corrected branch point):
    fold: the omega_h component of the branch tangent,
    flip: det(Phi + I) (a real multiplier through -1),
    Neimark-Sacker: |mu| - 1 of the complex pair nearest the unit circle,
    grazing: min over the orbit of lambda minus b (the contact-only orbit, exact up to the touch).

Usage (see README.md beside this file):
    python3 tests/reference/facegear_ref.py default   > tests/data/reference/independent_default.json
    python3 tests/reference/facegear_ref.py second    > tests/data/reference/independent_second.json
"""

import argparse
import datetime
import hashlib
import json
import math
import os
import platform
import sys
import time

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")
LAM, DLAM = 5, 11


def log(*a):
    print(*a, file=sys.stderr, flush=True)


class FaceGearRef:
    """The dimensionless 6-DOF model, states [y1, z1, y2, z2, x2, lam, then their rates]."""

    def __init__(self, p, rtol):
        a, d = math.radians(p["alpha_deg"]), math.radians(p["delta_deg"])
        p1, p2, p3, p4 = math.sin(a), math.cos(a), math.cos(d), math.sin(d)
        arm = 1.0 if p.get("rot_coupling", "paper") == "paper" else p2
        self.c_rot = p2 * arm
        mu1, mu2 = p["mu1"], p["mu2"]
        kap = [p["kappa_y1"], p["kappa_z1"], p["kappa_y2"], p["kappa_z2"], p["kappa_x2"]]
        zet = [p["zeta_y1"], p["zeta_z1"], p["zeta_y2"], p["zeta_z2"], p["zeta_x2"]]
        # Support equations s'' + 2 zeta_s s' + kappa_s s + k_s G = 0 (signs of Eq. 12).
        k_s = [p2 * mu1, p1 * mu1, -p2 * mu2, -p1 * p4 * mu2, -p1 * p3 * mu2]
        # lam'' + c_rot G + p1 p3 x2'' - p2 y1'' + p2 y2'' - p1 z1'' + p1 p4 z2'' = f1m - fe.
        w_s = [p2, p1, -p2, -p1 * p4, -p1 * p3]  # lam'' = ... + sum w_s s''
        a0 = np.zeros((12, 12))
        a0[0:6, 6:12] = np.eye(6)
        for s in range(5):
            a0[6 + s, s] = -kap[s]
            a0[6 + s, 6 + s] = -2.0 * zet[s]
            a0[DLAM, :] += w_s[s] * a0[6 + s, :]
        # Coefficient of G in each acceleration.
        coef = np.zeros(12)
        coef[6:11] = [-k for k in k_s]
        coef[DLAM] = sum(w_s[s] * coef[6 + s] for s in range(5)) - self.c_rot
        a0[:, DLAM] += coef * 2.0 * p["zeta_m"]  # G = 2 zeta_m lam' + kappa(tau) g(lam)
        self.a0, self.coef = a0, coef
        self.k_s, self.kap = k_s, kap
        self.eps = np.array(p["eps"], float)
        self.thk = np.array(p["theta_k"], float)
        self.ik = np.arange(1, len(self.eps) + 1, dtype=float)
        self.ebar = np.array(p["e_bar"], float)
        self.the = np.array(p["theta_e"], float)
        self.ie = np.arange(1, len(self.ebar) + 1, dtype=float)
        self.f1m = p["f1m"]
        assert p.get("f1v_amp", 0.0) == 0.0, "f1v not implemented in the reference"
        assert p.get("backlash", "deadzone") == "deadzone"
        self.b = p["b"]
        self.rtol = rtol
        self.atol = rtol
        self.saltation_max = 0.0
        self.crossings = 0

    # -- the field -------------------------------------------------------------------------
    def kappa(self, tau, om):
        return 1.0 + np.dot(self.eps, np.cos(self.ik * om * tau + self.thk))

    def dkappa_dom(self, tau, om):
        return -np.dot(self.eps * self.ik * tau, np.sin(self.ik * om * tau + self.thk))

    def minus_fe(self, tau, om):
        # -fe = +omega^2 sum i^2 ebar_i cos(i omega tau + theta_e_i)
        return om * om * np.dot(self.ie**2 * self.ebar, np.cos(self.ie * om * tau + self.the))

    def dminus_fe_dom(self, tau, om):
        ph = self.ie * om * tau + self.the
        return 2.0 * om * np.dot(self.ie**2 * self.ebar, np.cos(ph)) - om * om * np.dot(
            self.ie**3 * self.ebar * tau, np.sin(ph)
        )

    def gap(self, lam, r):
        return 0.0 if r == 0 else lam - r * self.b

    def f(self, tau, x, r, om):
        dx = self.a0 @ x
        kap = self.kappa(tau, om)
        dx += self.coef * (kap * self.gap(x[LAM], r))
        dx[DLAM] += self.f1m + self.minus_fe(tau, om)
        return dx

    def f_var(self, tau, y, r, om):
        """State (12), monodromy (144, row-major), omega-sensitivity (12)."""
        x, phi, xw = y[:12], y[12:156].reshape(12, 12), y[156:168]
        kap = self.kappa(tau, om)
        slope = 0.0 if r == 0 else kap
        out = np.empty(168)
        out[:12] = self.f(tau, x, r, om)
        dphi = self.a0 @ phi + slope * np.outer(self.coef, phi[LAM, :])
        out[12:156] = dphi.ravel()
        dxw = self.a0 @ xw + self.coef * (slope * xw[LAM])
        dxw += self.coef * (self.dkappa_dom(tau, om) * self.gap(x[LAM], r))
        dxw[DLAM] += self.dminus_fe_dom(tau, om)
        out[156:] = dxw
        return out

    def region(self, lam):
        return 1 if lam > self.b else (-1 if lam < -self.b else 0)

    # -- the flow --------------------------------------------------------------------------
    def _events(self, r):
        b = self.b
        evs = []
        if r == 0:
            e1 = lambda t, y: y[LAM] - b  # noqa: E731
            e1.terminal, e1.direction = True, 1.0
            e2 = lambda t, y: y[LAM] + b  # noqa: E731
            e2.terminal, e2.direction = True, -1.0
            evs = [(e1, 1), (e2, -1)]
        elif r == 1:
            e = lambda t, y: y[LAM] - b  # noqa: E731
            e.terminal, e.direction = True, -1.0
            evs = [(e, 0)]
        else:
            e = lambda t, y: y[LAM] + b  # noqa: E731
            e.terminal, e.direction = True, 1.0
            evs = [(e, 0)]
        return evs

    def flow(self, x0, t0, t1, om, var=False, extremes=False, only=None, rtol=None):
        """Integrates from t0 to t1. `only` = a region to hold (no events: the smooth
        continuation of that region's field). Returns dict with x, phi, xw, lam_min, lam_max."""
        rtol = rtol or self.rtol
        atol = rtol
        if var:
            y = np.concatenate([x0, np.eye(12).ravel(), np.zeros(12)])
        else:
            y = np.array(x0, float)
        r = self.region(x0[LAM]) if only is None else only
        t = t0
        lam_min, lam_max = math.inf, -math.inf
        pieces = 0
        while t < t1:
            evs = [] if only is not None else self._events(r)
            fun = (lambda tt, yy, r=r: self.f_var(tt, yy, r, om)) if var else (
                lambda tt, yy, r=r: self.f(tt, yy, r, om)
            )
            sol = solve_ivp(
                fun,
                (t, t1),
                y,
                method="DOP853",
                rtol=rtol,
                atol=atol,
                events=[e for e, _ in evs] or None,
                dense_output=extremes,
            )
            if sol.status < 0:
                raise RuntimeError(sol.message)
            pieces += 1
            if pieces > 100000:
                raise RuntimeError("too many pieces (chattering?)")
            if extremes:
                lo, hi = self._extremes(sol)
                lam_min, lam_max = min(lam_min, lo), max(lam_max, hi)
            if sol.status == 1:
                k = next(i for i, te in enumerate(sol.t_events) if len(te))
                t = sol.t_events[k][0]
                y = sol.y_events[k][0].copy()
                new = evs[k][1]
                fb = self.f(t, y[:12], r, om)
                fa = self.f(t, y[:12], new, om)
                self.saltation_max = max(self.saltation_max, float(np.max(np.abs(fa - fb))))
                self.crossings += 1
                r = new
            else:
                t, y = t1, sol.y[:, -1].copy()
        out = {"x": y[:12], "lam_min": lam_min, "lam_max": lam_max}
        if var:
            out["phi"] = y[12:156].reshape(12, 12)
            out["xw"] = y[156:168]
        return out

    @staticmethod
    def _extremes(sol):
        ts = sol.t
        fine = np.concatenate([np.linspace(ts[i], ts[i + 1], 16, endpoint=False) for i in range(len(ts) - 1)] + [ts[-1:]])
        lam = sol.sol(fine)[LAM]
        dl = sol.sol(fine)[DLAM]
        vals = [lam[0], lam[-1]]
        for i in range(len(fine) - 1):
            if dl[i] == 0.0 or dl[i] * dl[i + 1] < 0.0:
                tz = brentq(lambda tt: sol.sol(tt)[DLAM], fine[i], fine[i + 1], xtol=1e-15, rtol=1e-15)
                vals.append(sol.sol(tz)[LAM])
        return min(vals), max(vals)

    def static_equilibrium(self):
        g = self.f1m / self.c_rot
        x = np.zeros(12)
        for s in range(5):
            x[s] = -self.k_s[s] * g / self.kap[s]
        x[LAM] = self.b + g
        return x

    # -- maps --------------------------------------------------------------------------------
    def pmap(self, x, om, n, var=True, extremes=False, only=None):
        T = 2.0 * math.pi / om
        out = self.flow(x, 0.0, n * T, om, var=var, extremes=extremes, only=only)
        if var:
            fT = self.f(n * T, out["x"], self.region(out["x"][LAM]) if only is None else only, om)
            out["pw"] = out["xw"] + fT * (-n * T / om)  # d(nT)/domega = -nT/omega
        return out

    def settle(self, x, om, periods, rtol=1e-9):
        T = 2.0 * math.pi / om
        for k in range(periods):
            x = self.flow(x, 0.0, T, om, rtol=rtol)["x"]
        return x

    def newton(self, x, om, n, tol=1e-11, maxit=30, only=None):
        for it in range(maxit):
            m = self.pmap(x, om, n, only=only)
            res = m["x"] - x
            dx = np.linalg.solve(m["phi"] - np.eye(12), -res)
            x = x + dx
            if np.max(np.abs(dx)) < tol * max(1.0, np.max(np.abs(x))):
                m = self.pmap(x, om, n, extremes=True, only=only)
                return x, m, it + 1
        raise RuntimeError(f"Newton failed at omega {om}: |dx| {np.max(np.abs(dx))}")


# -- continuation -------------------------------------------------------------------------------
class Point:
    def __init__(self, X, m, tangent, n):
        self.X, self.m, self.t, self.n = X, m, tangent, n
        mu = np.linalg.eigvals(m["phi"])
        self.mu = mu[np.argsort(-np.abs(mu))]

    @property
    def om(self):
        return self.X[12]


def jac(m):
    return np.hstack([m["phi"] - np.eye(12), m["pw"][:, None]])


def null_tangent(J, prev):
    _, _, vt = np.linalg.svd(J)
    t = vt[-1]
    if prev is not None and np.dot(t, prev) < 0:
        t = -t
    return t / np.linalg.norm(t)


def correct(model, n, X0, t0, h, maxit=8, tol=1e-11, extremes=False, only=None):
    """Corrected branch point with t0 . (X - X0) = h, from the predictor X0 + h t0."""
    X = X0 + h * t0
    for it in range(maxit):
        m = model.pmap(X[:12], X[12], n, only=only)
        F = m["x"] - X[:12]
        J = jac(m)
        A = np.vstack([J, t0[None, :]])
        rhs = -np.concatenate([F, [np.dot(t0, X - X0) - h]])
        dX = np.linalg.solve(A, rhs)
        X = X + dX
        if np.max(np.abs(dX)) < tol * max(1.0, np.max(np.abs(X))):
            m = model.pmap(X[:12], X[12], n, extremes=extremes, only=only)
            return X, m, it + 1
    return None


def psi_tests(p, b):
    mu = p.mu
    pairs = [z for z in mu if z.imag > 1e-9]
    ns = min((abs(z) - 1.0 for z in pairs), key=abs) if pairs else None
    return {
        "fold": p.t[12],
        "flip": float(np.real(np.prod(mu + 1.0))),
        "ns": ns,
        "graze_p": p.m["lam_min"] - b,
        "graze_m": p.m["lam_min"] + b,
    }


def refine(model, n, a, bpt, h_b, kind, b):
    """Illinois secant on the arclength from branch point a for the root of test `kind`."""
    only = 1 if kind == "graze_p" else None

    def at(h):
        if kind == "graze_p":
            r = correct(model, n, a.X, a.t, h, extremes=True, only=1)
        else:
            r = correct(model, n, a.X, a.t, h, extremes=False)
        if r is None:
            raise RuntimeError("corrector failed in refine")
        X, m, _ = r
        t = null_tangent(jac(m), a.t)
        p = Point(X, m, t, n)
        return psi_tests(p, b)[kind], p

    lo, hi = 0.0, h_b
    flo, plo = at(lo) if kind == "graze_p" else (psi_tests(a, b)[kind], a)
    fhi, phi = at(hi)
    side = 0
    best = None
    for it in range(60):
        h = hi - fhi * (hi - lo) / (fhi - flo)
        fh, ph = at(h)
        best = (h, fh, ph, it + 1)
        if fh == 0.0 or abs(hi - lo) < 1e-12 or abs(fh) < 1e-14:
            break
        if (fh > 0) == (fhi > 0):
            hi, fhi, phi = h, fh, ph
            if side == -1:
                flo *= 0.5
            side = -1
        else:
            lo, flo, plo = h, fh, ph
            if side == 1:
                fhi *= 0.5
            side = 1
        if abs(hi - lo) < 1e-12:
            break
    h, fh, p, its = best
    return p, fh, its, abs(hi - lo)


def describe(model, p, kind, fval, its, width, b):
    mu = p.mu
    if not math.isfinite(p.m["lam_min"]):
        # The secant's trials skip the dense output; the point's extremes from one more pass.
        p.m.update(model.pmap(p.X[:12], p.om, p.n, var=False, extremes=True))
    d = {
        "kind": kind,
        "omega": p.om,
        "period": p.n,
        "test": fval,
        "secant_iterations": its,
        "bracket": width,
        "multipliers": [[z.real, z.imag] for z in mu],
        "lam_min": p.m["lam_min"],
        "lam_max": p.m["lam_max"],
        "section": list(p.X[:12]),
    }
    if kind == "flip":
        real = [z for z in mu if abs(z.imag) < 1e-9]
        d["critical"] = min(real, key=lambda z: abs(z + 1)).real
    elif kind == "fold":
        real = [z for z in mu if abs(z.imag) < 1e-9]
        d["critical"] = min(real, key=lambda z: abs(z - 1)).real
    elif kind == "ns":
        pairs = [z for z in mu if z.imag > 1e-9]
        z = min(pairs, key=lambda z: abs(abs(z) - 1))
        d["critical"] = [z.real, z.imag]
        d["modulus"] = abs(z)
    return d


def continue_branch(model, n, p0, om_lo, om_hi, ds0, ds_max, max_points, stop=None, out=None):
    """Pseudo-arclength continuation from p0 along p0.t; returns (points, special points)."""
    b = model.b
    pts = [p0]
    specials = []
    ds = ds0
    cur = p0
    t0 = time.time()
    while len(pts) < max_points:
        r = correct(model, n, cur.X, cur.t, ds, extremes=True)
        if r is None or np.linalg.norm(r[0] - cur.X) > 3 * ds:
            ds *= 0.5
            if ds < 1e-7:
                log("step too small; stop")
                break
            continue
        X, m, its = r
        t = null_tangent(jac(m), cur.t)
        nxt = Point(X, m, t, n)
        fa, fb = psi_tests(cur, b), psi_tests(nxt, b)
        for kind in ["fold", "flip", "ns", "graze_p", "graze_m"]:
            va, vb = fa[kind], fb[kind]
            if va is None or vb is None or not (va * vb < 0):
                continue
            if kind == "graze_m":
                log(f"  back-contact grazing between {cur.om:.6f} and {nxt.om:.6f} (not refined)")
                continue
            if kind == "ns" and abs(va) > 0.2:
                continue  # the nearest pair changed, no pair on the circle
            try:
                p, fv, it_s, width = refine(model, n, cur, nxt, ds, kind, b)
            except RuntimeError as e:
                log(f"  refine {kind} failed: {e}")
                continue
            d = describe(model, p, kind, fv, it_s, width, b)
            if kind == "ns" and abs(d["modulus"] - 1.0) > 1e-6:
                log(f"  ns candidate at {p.om:.7f} is not on the circle ({d['modulus']}); dropped")
                continue
            specials.append(d)
            log(f"  {kind:8s} period-{n} omega {p.om:.10f} test {fv:.2e} crit {d.get('critical')}"
                f" ({it_s} its, {time.time() - t0:.0f} s)")
            if out is not None:
                out()
        pts.append(nxt)
        cur = nxt
        if its <= 3:
            ds = min(ds * 1.4, ds_max)
        elif its >= 6:
            ds *= 0.6
        if len(pts) % 25 == 0:
            log(f" point {len(pts)} omega {cur.om:.5f} ds {ds:.3g} |mu|max {abs(cur.mu[0]):.4f}"
                f" ({time.time() - t0:.0f} s)")
        if not (om_lo <= cur.om <= om_hi):
            break
        if stop is not None and stop(cur):
            break
    return pts, specials


def start_point(model, x, om, n, direction=1.0):
    x, m, _ = model.newton(x, om, n)
    X = np.concatenate([x, [om]])
    t = null_tangent(jac(m), None)
    if t[12] * direction < 0:
        t = -t
    return Point(X, m, t, n)


def floquet_at(model, x, om, n):
    x, m, its = model.newton(x, om, n)
    mu = np.linalg.eigvals(m["phi"])
    mu = mu[np.argsort(-np.abs(mu))]
    T = 2.0 * math.pi / om
    orbit = [x]
    for k in range(1, n):
        orbit.append(model.flow(orbit[-1], 0.0, T, om)["x"])
    return {
        "omega": om,
        "period": n,
        "section": list(x),
        "orbit": [list(p) for p in orbit],
        "multipliers": [[z.real, z.imag] for z in mu],
        "det_phi": float(np.linalg.det(m["phi"])),
        "lam_min": m["lam_min"],
        "lam_max": m["lam_max"],
        "newton_iterations": its,
        "residual": float(np.max(np.abs(m["x"] - x))),
    }


def provenance(model, params_path, args, t_start):
    with open(params_path, "rb") as fh:
        sha = hashlib.sha256(fh.read()).hexdigest()
    return {
        "script": "tests/reference/facegear_ref.py",
        "command": " ".join(["python3", "tests/reference/facegear_ref.py"] + sys.argv[1:]),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "integrator": "scipy.integrate.solve_ivp DOP853, one call per smooth piece, terminal events on lam = +-b",
        "rtol": model.rtol,
        "atol": model.atol,
        "newton_tol": "max |dx| < 1e-11 (relative to max(1, |x|))",
        "secant": "Illinois on the arclength, to a bracket < 1e-12 or |test| < 1e-14",
        "saltation": "identity (field continuous at lam = +-b); largest |f_after - f_before| measured at a crossing:",
        "saltation_max": model.saltation_max,
        "crossings": model.crossings,
        "params": os.path.relpath(params_path, os.path.join(HERE, "..", "..")),
        "params_sha256": sha,
        "cpu_seconds": time.process_time() - t_start,
    }


# -- drivers ------------------------------------------------------------------------------------
def branch_summary(pts):
    return [[p.om, p.X[LAM], p.X[DLAM], abs(p.mu[0]), p.m["lam_min"]] for p in pts]


def switch_to_double(model, flip, ds0=0.01):
    """The period-2 branch through a flip point: from the -1 eigenvector, along it."""
    x, om = np.array(flip["section"]), flip["omega"]
    x, m, _ = model.newton(x, om, 1)
    w, v = np.linalg.eig(m["phi"])
    k = int(np.argmin(np.abs(w + 1.0)))
    v = np.real(v[:, k])
    v /= np.linalg.norm(v)
    X0 = np.concatenate([x, [om]])
    m2 = model.pmap(x, om, 2, extremes=True)
    t0 = np.concatenate([v, [0.0]])
    p0 = Point(X0, m2, t0, 2)
    r = correct(model, 2, X0, t0, ds0, extremes=True)
    if r is None:
        raise RuntimeError("no period-2 branch from the flip")
    X, m, _ = r
    t = null_tangent(jac(m), t0)
    return p0, Point(X, m, t, 2)


def run(params_path, out_path, om_lo, om_hi, floquet_oms, p2_oms, rtol, max_p2_branches):
    t_start = time.process_time()
    p = json.load(open(params_path))
    model = FaceGearRef(p, rtol)
    result = {"provenance": None, "params": p, "special_points": [], "floquet": [], "branches": []}

    def save():
        result["provenance"] = provenance(model, params_path, None, t_start)
        tmp = out_path + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(result, fh, indent=1)
        os.replace(tmp, out_path)

    x = model.settle(model.static_equilibrium(), om_lo, 400)
    p0 = start_point(model, x, om_lo, 1, +1.0)
    log(f"period-1 branch from omega {om_lo}")
    specials = result["special_points"]
    pts, sp = continue_branch(model, 1, p0, om_lo - 1e-9, om_hi, 0.01, 0.05, 4000, out=None)
    specials.extend(sp)
    result["branches"].append({"period": 1, "from": om_lo, "points": branch_summary(pts),
                               "columns": ["omega", "lam", "dlam", "max_abs_mu", "lam_min"]})
    save()
    for om in floquet_oms:
        near = min(pts, key=lambda q: abs(q.om - om))
        result["floquet"].append(floquet_at(model, near.X[:12], om, 1))
        save()
    flips = [s for s in sp if s["kind"] == "flip" and s["period"] == 1]
    done = 0
    for fl in sorted(flips, key=lambda s: s["omega"]):
        if done >= max_p2_branches or fl["omega"] < 1.0:
            continue
        if any(abs(fl["omega"] - b["rejoins"]) < 1e-6 for b in result["branches"] if "rejoins" in b):
            continue
        log(f"period-2 branch from the flip at {fl['omega']:.7f}")
        try:
            q0, q1 = switch_to_double(model, fl)
        except RuntimeError as e:
            log(f"  {e}")
            continue
        others = [np.concatenate([o["section"], [o["omega"]]]) for o in flips if o is not fl]

        def stop(c, others=others):
            return any(np.linalg.norm(c.X - o) < 2e-2 for o in others)

        pts2, sp2 = continue_branch(model, 2, q1, om_lo, om_hi, 0.005, 0.03, 2500, stop=stop)
        sp2 = [s for s in sp2 if not (s["kind"] == "flip" and abs(s["omega"] - fl["omega"]) < 1e-6)]
        end = pts2[-1]
        rejoin = min(flips, key=lambda o: np.linalg.norm(end.X - np.concatenate([o["section"], [o["omega"]]])))
        # flips of P^2 at the rejoin are the period-1 branch's own (a branch point), not new
        sp2 = [s for s in sp2 if not (s["kind"] == "flip" and abs(s["omega"] - rejoin["omega"]) < 1e-4)]
        specials.extend(sp2)
        result["branches"].append({"period": 2, "from": fl["omega"], "rejoins": rejoin["omega"],
                                   "points": branch_summary([q0] + pts2)})
        for om in p2_oms:
            if min(q.om for q in pts2) < om < max(q.om for q in pts2):
                near = min(pts2, key=lambda q: abs(q.om - om))
                result["floquet"].append(floquet_at(model, near.X[:12], om, 2))
        done += 1
        save()
    save()
    log(f"done: {len(specials)} special points, {time.process_time() - t_start:.0f} s CPU")


def fold_law(set_name, rtol):
    """The square-root law at each fold of a committed output: a fold located by the existence
    of its orbit (to a bracket d in omega_h) has its multiplier nearest +1 at 1 - a sqrt(d) from
    +1. Two corrected branch points at arclength +-h from each fold give a on each side."""
    t_start = time.process_time()
    path = os.path.join(DATA, "reference", f"independent_{set_name}.json")
    result = json.load(open(path))
    model = FaceGearRef(result["params"], rtol)
    laws = []
    for s in result["special_points"]:
        if s["kind"] != "fold":
            continue
        n, om = s["period"], s["omega"]
        x = np.array(s["section"])
        X = np.concatenate([x, [om]])
        m = model.pmap(x, om, n)
        t = null_tangent(jac(m), None)
        sides = []
        for sign in (1.0, -1.0):
            r = correct(model, n, X, t, sign * 5e-4)
            if r is None:
                continue
            Xs, ms, _ = r
            mu = np.linalg.eigvals(ms["phi"])
            real = [z.real for z in mu if abs(z.imag) < 1e-9]
            near = min(real, key=lambda z: abs(z - 1.0))
            d = abs(Xs[12] - om)
            sides.append({"omega": Xs[12], "mu_near_1": near, "a": abs(1.0 - near) / math.sqrt(d)})
        laws.append({"omega": om, "period": n, "sides": sides})
        log(f"fold {om:.7f} period-{n}: " + ", ".join(f"{q['omega']:.7f} mu {q['mu_near_1']:.6f} a {q['a']:.2f}" for q in sides))
    slopes = []
    for s in result["special_points"]:
        if s["kind"] != "flip":
            continue
        n, om = s["period"], s["omega"]
        x = np.array(s["section"])
        X = np.concatenate([x, [om]])
        m = model.pmap(x, om, n)
        t = null_tangent(jac(m), None)
        sides = []
        for sign in (1.0, -1.0):
            r = correct(model, n, X, t, sign * 5e-4)
            if r is None:
                continue
            Xs, ms, _ = r
            mu = np.linalg.eigvals(ms["phi"])
            real = [z.real for z in mu if abs(z.imag) < 1e-9]
            near = min(real, key=lambda z: abs(z + 1.0))
            sides.append({"omega": Xs[12], "mu_near_m1": near,
                          "slope": abs(near + 1.0) / abs(Xs[12] - om)})
        slopes.append({"omega": om, "period": n, "sides": sides})
        log(f"flip {om:.7f} period-{n}: " + ", ".join(f"{q['omega']:.7f} mu {q['mu_near_m1']:.6f} slope {q['slope']:.2f}" for q in sides))
    result["flip_slope"] = {
        "about": "per flip and side: a corrected branch point at arclength 5e-4 from the flip, its real multiplier nearest -1 and slope = |mu + 1| / |omega - omega_flip|",
        "flips": slopes,
    }
    result["fold_law"] = {
        "command": " ".join(["python3", "tests/reference/facegear_ref.py"] + sys.argv[1:]),
        "cpu_seconds": time.process_time() - t_start,
        "about": "per fold and side: a corrected branch point at arclength 5e-4 from the fold, its multiplier nearest +1 and a = |1 - mu| / sqrt(|omega - omega_fold|)",
        "folds": laws,
    }
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=1)
    os.replace(tmp, path)


def tolerance_check(set_name, picks, rtols):
    """Re-locates a few committed special points at other tolerances (the reference's own error):
    from a corrected branch point at arclength -5e-4 along the tangent, the same secant."""
    t_start = time.process_time()
    path = os.path.join(DATA, "reference", f"independent_{set_name}.json")
    result = json.load(open(path))
    rows = []
    for kind, period, near in picks:
        s = min((q for q in result["special_points"] if q["kind"] == kind and q["period"] == period),
                key=lambda q: abs(q["omega"] - near))
        for rtol in rtols:
            model = FaceGearRef(result["params"], rtol)
            n, om = s["period"], s["omega"]
            x = np.array(s["section"])
            X = np.concatenate([x, [om]])
            only = 1 if kind == "graze_p" else None
            m = model.pmap(x, om, n, only=only)
            t = null_tangent(jac(m), None)
            Xa, ma, _ = correct(model, n, X, t, -5e-4, extremes=True)
            a = Point(Xa, ma, null_tangent(jac(ma), t), n)
            p, fv, its, width = refine(model, n, a, None, 1e-3, kind, model.b)
            rows.append({"kind": kind, "period": n, "rtol": rtol, "omega": p.om,
                         "committed": om, "difference": p.om - om})
            log(f"{kind} {om:.10f} at rtol {rtol:g}: {p.om:.12f} ({p.om - om:+.2e})")
    result["tolerance_check"] = {
        "command": " ".join(["python3", "tests/reference/facegear_ref.py"] + sys.argv[1:]),
        "about": "special points re-located at other tolerances from a branch point 5e-4 away",
        "cpu_seconds": time.process_time() - t_start,
        "rows": rows,
    }
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=1)
    os.replace(tmp, path)


def scan(set_name, start_kind, start_near, om_stop, step, rtol):
    """A natural-parameter scan of the period-1 branch from a committed special point to
    om_stop at a fixed omega step: Newton at each step from the last orbit, and a bisection to
    1e-11 in omega wherever the number of multipliers outside the unit circle changes by a
    complex pair (Neimark-Sacker points closer together than the arclength step). New points are
    added to special_points with found_by = "scan"."""
    t_start = time.process_time()
    path = os.path.join(DATA, "reference", f"independent_{set_name}.json")
    result = json.load(open(path))
    model = FaceGearRef(result["params"], rtol)
    s0 = min((q for q in result["special_points"] if q["kind"] == start_kind and q["period"] == 1),
             key=lambda q: abs(q["omega"] - start_near))

    def orbit(x, om):
        x, m, _ = model.newton(x, om, 1)
        mu = np.linalg.eigvals(m["phi"])
        return x, m, mu, int(np.sum(np.abs(mu) > 1.0))

    om = s0["omega"] + step
    x, m, mu, n_out = orbit(np.array(s0["section"]), om)
    found = []
    while om + step <= om_stop:
        om2 = om + step
        x2, m2, mu2, n2 = orbit(x, om2)
        if n2 != n_out:
            lo, hi, xlo, nlo = om, om2, x, n_out
            while hi - lo > 1e-11:
                mid = 0.5 * (lo + hi)
                xm, mm, mum, nm = orbit(xlo, mid)
                if nm == nlo:
                    lo, xlo = mid, xm
                else:
                    hi = mid
            xp, mp, mup, _ = orbit(xlo, lo)
            mup = mup[np.argsort(-np.abs(mup))]
            pair = min((z for z in mup if z.imag > 1e-9), key=lambda z: abs(abs(z) - 1.0), default=None)
            kind = "ns" if pair is not None and abs(abs(pair) - 1.0) < 1e-6 else "other"
            d = {"kind": kind, "omega": lo, "period": 1, "test": None if pair is None else abs(pair) - 1.0,
                 "secant_iterations": None, "bracket": hi - lo, "found_by": "scan",
                 "multipliers": [[z.real, z.imag] for z in mup], "lam_min": mp["lam_min"],
                 "lam_max": mp["lam_max"], "section": list(xp)}
            if pair is not None:
                d["critical"] = [pair.real, pair.imag]
                d["modulus"] = abs(pair)
            found.append(d)
            log(f"scan: {kind} at {lo:.10f} (outside {n_out} -> {n2}), pair {pair}")
        om, x, n_out = om2, x2, n2
    known = [q["omega"] for q in result["special_points"] if q["period"] == 1]
    new = [d for d in found if d["kind"] == "ns" and min(abs(d["omega"] - k) for k in known) > 1e-6]
    result["special_points"].extend(new)
    result.setdefault("scans", []).append({
        "command": " ".join(["python3", "tests/reference/facegear_ref.py"] + sys.argv[1:]),
        "from": s0["omega"], "to": om_stop, "step": step, "cpu_seconds": time.process_time() - t_start,
        "found": [d["omega"] for d in found], "added": [d["omega"] for d in new],
    })
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=1)
    os.replace(tmp, path)


def fill_extremes(set_name, rtol):
    """lam_min / lam_max of special points written without them (the secant's last trial skips
    the dense output: a run before describe() recomputed them wrote +-Infinity). Idempotent."""
    path = os.path.join(DATA, "reference", f"independent_{set_name}.json")
    with open(path) as fh:
        result = json.load(fh)
    model = FaceGearRef(result["params"], rtol)
    filled = 0
    for s in result["special_points"]:
        if not (math.isfinite(s["lam_min"]) and math.isfinite(s["lam_max"])):
            m = model.pmap(np.array(s["section"]), s["omega"], s["period"], var=False, extremes=True)
            s["lam_min"], s["lam_max"] = m["lam_min"], m["lam_max"]
            filled += 1
    result.setdefault("extremes_filled", []).append(
        {"command": " ".join(["python3", "tests/reference/facegear_ref.py"] + sys.argv[1:]), "points": filled})
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(result, fh, indent=1, allow_nan=False)
    os.replace(tmp, path)
    log(f"{filled} special points given their lam_min / lam_max")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("set", choices=["default", "second", "folds-default", "folds-second", "check-default", "scan-second", "extremes-default", "extremes-second"])
    ap.add_argument("--rtol", type=float, default=1e-12)
    ap.add_argument("--out")
    a = ap.parse_args()
    if a.set.startswith("extremes-"):
        fill_extremes(a.set[len("extremes-"):], a.rtol)
    elif a.set.startswith("folds-"):
        fold_law(a.set[len("folds-"):], a.rtol)
    elif a.set == "scan-second":
        # The continuation's arclength step (up to 0.05) spans the pair of Neimark-Sacker
        # points near 1.844 / 1.859 (a stable window 0.015 wide): a fixed step of 0.0025.
        scan("second", "ns", 1.6256, 1.955, 0.0025, a.rtol)
    elif a.set == "check-default":
        picks = [("flip", 1, 1.1577), ("fold", 2, 1.2074), ("ns", 2, 1.2013), ("graze_p", 1, 0.5259)]
        tolerance_check("default", picks, [1e-11, 1e-13])
    elif a.set == "default":
        run(os.path.join(DATA, "params", "default.json"),
            a.out or os.path.join(DATA, "reference", "independent_default.json"),
            0.5, 2.5, [0.8, 1.03, 1.4, 1.8, 2.25], [1.22], a.rtol, 4)
    else:
        run(os.path.join(DATA, "params", "second.json"),
            a.out or os.path.join(DATA, "reference", "independent_second.json"),
            0.5, 2.5, [0.8, 1.03, 1.6], [], a.rtol, 1)


if __name__ == "__main__":
    main()
