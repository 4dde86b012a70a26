#!/usr/bin/env python3
"""Edges of the damped Mathieu equation's principal parametric tongue, independently of facegear.

    x'' + 2 zeta x' + (1 + eps cos(omega t)) x = 0

The monodromy matrix Phi over one period T = 2 pi / omega is integrated with SciPy's DOP853 at
rtol 1e-12, atol 1e-14 (both unit vectors at once). A tongue edge is where a multiplier equals -1,
i.e. where the characteristic polynomial of Phi vanishes at -1: F(omega) = 1 + tr Phi + det Phi = 0
(a different test function from the engine's, which locates rho - 1 = 0 on eigenvalues of a
period-locked RK8 monodromy). Roots by brentq (xtol 1e-14) on the sign changes of F over a fine
omega grid. Writes JSON to stdout:

    python3 tests/reference/mathieu_tongue.py > tests/data/stability-mathieu-reference.json

Needs numpy and scipy (not needed by the tests, which read the committed JSON).
"""

import json
import platform
import sys

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

ZETA = 0.02
EPS = [0.2, 0.3, 0.4, 0.5]
OMEGA_RANGE = (1.5, 2.5)
RTOL, ATOL = 1e-12, 1e-14


def monodromy(zeta, eps, omega):
    def rhs(t, y):
        k = 1.0 + eps * np.cos(omega * t)
        x1, v1, x2, v2 = y
        return [v1, -2.0 * zeta * v1 - k * x1, v2, -2.0 * zeta * v2 - k * x2]

    period = 2.0 * np.pi / omega
    sol = solve_ivp(rhs, (0.0, period), [1.0, 0.0, 0.0, 1.0], method="DOP853", rtol=RTOL, atol=ATOL)
    if not sol.success:
        raise RuntimeError(sol.message)
    y = sol.y[:, -1]
    return np.array([[y[0], y[2]], [y[1], y[3]]])


def char_at_minus_one(zeta, eps, omega):
    phi = monodromy(zeta, eps, omega)
    return 1.0 + np.trace(phi) + np.linalg.det(phi)


def edges(zeta, eps):
    grid = np.linspace(OMEGA_RANGE[0], OMEGA_RANGE[1], 201)
    f = [char_at_minus_one(zeta, eps, w) for w in grid]
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], f[:-1], f[1:]):
        if fa == 0.0:
            roots.append(float(a))
        elif fa * fb < 0.0:
            roots.append(brentq(lambda w: char_at_minus_one(zeta, eps, w), a, b, xtol=1e-14, rtol=4 * np.finfo(float).eps))
    return roots


def main():
    out = {
        "description": "edges (omega) of the principal parametric tongue of x'' + 2 zeta x' + (1 + eps cos(omega t)) x = 0: roots of 1 + tr(Phi) + det(Phi) over omega in [1.5, 2.5]",
        "provenance": {
            "script": "tests/reference/mathieu_tongue.py",
            "integrator": f"scipy.integrate.solve_ivp DOP853 rtol={RTOL} atol={ATOL}",
            "root": "scipy.optimize.brentq xtol=1e-14 on sign changes over 201 grid points",
            "python": platform.python_version(),
            "numpy": np.__version__,
            "scipy": scipy.__version__,
        },
        "zeta": ZETA,
        "lines": [{"eps": e, "edges": edges(ZETA, e)} for e in EPS],
    }
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
