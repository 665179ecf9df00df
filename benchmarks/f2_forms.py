"""Which forms of the f2 ratio can the homogeneous-shear data fit?  A test of candidate forms
against the measured ratio, set by set.

    python benchmarks/f2_forms.py RUN_DIR...        (e.g. runs/ssset/*)

For each finished SS run folder the measured ratio of f2 to Table I's,
r = (f2/f1)/(a2/a1) = (a1/a2) (s/p) T^(1/2)/gamma_dot (``comparison.ss.fit.SSPoints``: it needs
no g0), with its standard error; the runs are grouped by their friction mu, and the runs that
the calibration leaves out (regime flags) are left out here too.  Each candidate form of r is
fitted to a set by weighted least squares (``scipy.optimize.least_squares``), each point's
variance that of r plus the form's slope times the error of nu (effective variance), and the
table gives chi2 for its degrees of freedom and the point that adds most to it:

- ``table-I``: r = 1 (the paper's f2);
- ``scale``: r = c (``F2Scale``);
- ``power``: r = c (1 - nu/nu_f)^-a, nu_f free above the densest run (``F2Power`` with its own
  singular point);
- ``power+kinetic``: the power form times (1 + k/(nu g0(nu))), g0 the paper's at nu_s = nu_f: the
  kinetic part of the viscosity of Lun et al. (1984), relative to the collisional part, falls as
  1/(nu g0), so this form can rise again on the dilute side;
- ``power-in-I``: r = c I^-b, the same two numbers as a function of the inertial number instead of
  nu (whether nu is the state variable the ratio follows).

A form fits when chi2/dof is within 3 standard deviations of 1 (chi2 < dof + 3 (2 dof)^(1/2)).
"""

from __future__ import annotations

import math

import numpy as np

from benchmarks.common import finished_runs, run_with_page
from comparison.ss.fit import SSPoints, read_ss_run
from theory.model import G0Paper

#: largest singular point of the power forms (G0Paper takes nu_s below 0.64)
NU_F_MAX = 0.6399


def _nu_f0(nu):
    """First guess of nu_f: 0.01 above the densest run, inside (nu_max, NU_F_MAX)."""
    return min(nu.max() + 0.01, 0.5 * (nu.max() + NU_F_MAX))


def _power(p, nu, I):
    c, a, nuf = p
    return c * (1.0 - nu / nuf) ** -a


def _kinetic(p, nu, I):
    c, a, nuf, k = p
    return _power((c, a, nuf), nu, I) * (1.0 + k / (nu * G0Paper(nuf)(nu)))


#: name -> (model r(params, nu, I), start(nu) -> first guess, lower bounds(nu), upper bounds)
FORMS = {
    "table-I": (lambda p, nu, I: np.ones_like(nu), None, None, None),
    "scale": (lambda p, nu, I: np.full_like(nu, p[0]), lambda nu: [1.0], lambda nu: [0.05], [20.0]),
    "power": (_power, lambda nu: [1.0, 0.1, _nu_f0(nu)], lambda nu: [0.05, 0.0, nu.max() + 1e-4],
              [20.0, 2.0, NU_F_MAX]),
    "power+kinetic": (_kinetic, lambda nu: [1.0, 0.1, _nu_f0(nu), 0.1],
                      lambda nu: [0.05, 0.0, nu.max() + 1e-4, -5.0], [20.0, 2.0, NU_F_MAX, 50.0]),
    "power-in-I": (lambda p, nu, I: p[0] * I ** -p[1], lambda nu: [1.0, 0.1], lambda nu: [0.05, -2.0],
                   [20.0, 2.0]),
}


def fit_form(name, nu, nu_se, I, r, r_se):
    """(params, chi2, per-point chi2) of one form fitted to the points."""
    from scipy.optimize import least_squares

    model, start, lo, hi = FORMS[name]

    def resid(p):
        m = model(p, nu, I)
        h = 1e-6
        slope = (model(p, nu + h, I) - model(p, nu - h, I)) / (2 * h) if name != "power-in-I" else 0.0
        return (r - m) / np.sqrt(r_se**2 + (slope * nu_se) ** 2)

    if start is None:
        z = resid(())
        return (), float(z @ z), z * z
    res = least_squares(resid, start(nu), bounds=(lo(nu), hi), x_scale="jac")
    z = resid(res.x)
    return tuple(res.x), float(z @ z), z * z


def main() -> None:
    sets: dict = {}
    for rf in finished_runs(__doc__, "SS"):
        run = read_ss_run(rf.path)
        sets.setdefault(run.mu, []).append(run)
    for mu in sorted(sets):
        runs = sorted(sets[mu], key=lambda r: r.I)
        left = [r.name for r in runs if not r.regime_ok]
        runs = [r for r in runs if r.regime_ok]
        pts = SSPoints.from_runs(runs, runs[0].e, runs[0].epsilon)
        nu, nu_se, r, r_se = pts.nu, pts.nu_se, pts.f2_ratio, pts.f2_ratio_se
        I = np.array([x.I for x in runs])
        print(f"\n## mu = {mu:g}: {len(runs)} runs" + (f" (left out, regime flags: {', '.join(left)})" if left else ""))
        print()
        print("| run | I | nu | measured f2 ratio |")
        print("| --- | --- | --- | --- |")
        for x, a, b, c in zip(runs, nu, r, r_se):
            print(f"| {x.name} | {x.I:.4f} | {a:.4f} ± {x.se['volume_fraction']:.4f} | {b:.3f} ± {c:.3f} |")
        print()
        print("| form | parameters | chi2 | dof | chi2/dof | fits | largest share of chi2 |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for name in FORMS:
            params, chi2, per = fit_form(name, nu, nu_se, I, r, r_se)
            dof = len(runs) - len(params)
            if dof <= 0:
                print(f"| {name} | | | {dof} | | (too few runs) | |")
                continue
            fits = chi2 < dof + 3 * math.sqrt(2 * dof)
            worst = int(np.argmax(per))
            print(f"| {name} | {', '.join(f'{v:.4g}' for v in params)} | {chi2:.1f} | {dof} | {chi2 / dof:.2f} | "
                  f"{'yes' if fits else 'no'} | I = {I[worst]:.3g}: {per[worst]:.1f} |")
    print("\nParameters: scale c; power c, a, nu_f; power+kinetic c, a, nu_f, k; power-in-I c, b.")


if __name__ == "__main__":
    run_with_page("f2-forms", "The f2 ratio: which forms the homogeneous-shear data fit", main)
