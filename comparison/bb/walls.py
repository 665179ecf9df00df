"""What the bumpy walls of a BB run do: slip, the first layer, and the energy balance.

Measured at each wall, with standard errors from block averages over the dump frames
(:func:`comparison.measure.blocking.blocked_se`) or, for the wall-force series of ``walls.dat``, from
:func:`dem.stats.estimate`:

* **slip**, the speed of the flow relative to the wall, by two definitions: ``slip`` (the
  contact-weighted mean velocity in x, relative to the wall sphere, of the flowing spheres
  touching wall spheres: each flow-wall contact of each frame counts once) and
  ``slip_profile`` (the mean velocity profile at the theory's boundary plane, relative to the
  wall: ``u(0)`` at the bottom, ``U - u(delta_DEM)`` at the top);
* **the first layer**: nu, T, shear and normal stress of the profile bins within one diameter
  of the theory's boundary plane;
* **the energy balance**.  Power in: ``-F_x v_x`` of the moving wall from ``walls.dat`` (the
  force of the flow on the top wall times its velocity), per unit wall area: ``s U``.
  Dissipation, per unit wall area, in flow-flow contacts and in the contacts of the flow with
  each wall, from the contact dump: at each contact the normal damping force (the normal force
  less its elastic part ``k_n overlap``) times the normal relative velocity, plus minus the
  tangential force times the tangential relative velocity at the contact point (spins
  included: ``v_1 - v_2 - (R_1 omega_1 + R_2 omega_2) x n``).  The tangential spring stores
  energy and gives it back, so its part is a dissipation only on the time average (the
  steady state has no trend in the stored energy).  The fluctuation-energy flux into the flow
  at each wall is ``Q_B = s u_slip - D_wall`` (s the wall's shear stress, u_slip the contact
  slip).  ``closure = (power_in - dissipation_total) / power_in`` checks the whole
  measurement: in steady state it is zero within its error.

Beside each, the theory: Eqs. 11-12 (``theory.model.Model.bumpy_slip`` / ``bumpy_flux``)
evaluated at the DEM's first-layer nu and T and its wall shear stress s (the model's u_B scales
as T^(1/2) and its wall dissipation as T^(3/2) at fixed nu and s; at T = p/(rho f1(nu)) these
are the model's own values, reported as ``theory_*_at_nu``), and the full solution's values
at its walls (``solution_*``).
"""

from __future__ import annotations

import math

import numpy as np

from comparison.measure.blocking import blocked_se
from comparison.measure.reader import FastDump, check_contact_header, iter_contacts
from dem.runfolder import read_columns
from dem.stats import estimate
from theory.kit.errors import ParameterError
from theory.kit.numfmt import format_pm

WALLS = ("bottom", "top")
#: Atom types: flowing spheres, bottom wall, top wall (dem's run-folder contract).
FLOW, BOTTOM, TOP = 1, 2, 3
#: Thickness of the first layer, in d, from the theory's boundary plane.
FIRST_LAYER = 1.0


def _est(mean, se):
    return {"mean": float(mean), "se": float(se) if se is not None and math.isfinite(se) else None}


def contact_terms(frame, contacts, kn: float) -> dict:
    """Per-frame sums of one dump frame and its contact frame (same step).

    Returns counts and sums per kind of contact ("ff", "bottom", "top"): ``n``, ``D_n``
    (normal damping dissipation), ``D_t`` (tangential work on the relative motion, minus),
    ``W`` (minus the whole contact force times the relative velocity) and, for the walls,
    ``slip`` (sum over contacts of the flow sphere's x velocity relative to the wall sphere,
    positive when the flow lags the moving wall or leads the resting one).
    """
    ids = frame.ids
    order = np.argsort(ids)
    sid = ids[order]

    def index(a):
        k = np.searchsorted(sid, a)
        k = np.clip(k, 0, len(sid) - 1)
        if not np.all(sid[k] == a):
            raise ParameterError("contacts", int(a[sid[k] != a][0]), f"an atom of the contact dump at step "
                                 f"{contacts.step} is not in the production dump")
        return order[k]

    i, j = index(contacts.id1), index(contacts.id2)
    F = contacts.force
    if contacts.parts is not None:
        Fn, Ft = contacts.parts
    else:
        Fn, Ft = F, np.zeros_like(F)
    if contacts.branch is None:
        raise ParameterError("contacts", None, "the contact dump has no branch vectors (bx by bz): the energy "
                             "balance needs the contact geometry")
    b = contacts.branch
    ti, tj = frame.types[i], frame.types[j]
    swap = (ti != FLOW) & (tj == FLOW)   # flowing sphere first
    sgn = np.where(swap, -1.0, 1.0)[:, None]
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    ti, tj = frame.types[i], frame.types[j]
    F, Fn, Ft, b = F * sgn, Fn * sgn, Ft * sgn, b * sgn
    r = np.linalg.norm(b, axis=1)
    n = b / r[:, None]
    Ri, Rj = frame.radius[i], frame.radius[j]
    v = frame.vel[i] - frame.vel[j]
    if frame.omega is not None:
        v = v - np.cross(Ri[:, None] * frame.omega[i] + Rj[:, None] * frame.omega[j], n)
    vn = np.einsum("ij,ij->i", v, n)
    vt = v - vn[:, None] * n
    fn = np.einsum("ij,ij->i", Fn, n)
    damping = fn - kn * (Ri + Rj - r)
    D_n = -damping * vn
    D_t = -np.einsum("ij,ij->i", Ft, vt)
    W = -np.einsum("ij,ij->i", F, v)
    slip = frame.vel[i, 0] - frame.vel[j, 0]
    out = {}
    for kind, mask in (("ff", (ti == FLOW) & (tj == FLOW)), ("bottom", (ti == FLOW) & (tj == BOTTOM)),
                       ("top", (ti == FLOW) & (tj == TOP))):
        out[f"n_{kind}"] = float(mask.sum())
        out[f"Dn_{kind}"] = float(D_n[mask].sum())
        out[f"Dt_{kind}"] = float(D_t[mask].sum())
        out[f"W_{kind}"] = float(W[mask].sum())
        if kind != "ff":
            s = slip[mask].sum()
            out[f"slip_{kind}"] = float(s if kind == "bottom" else -s)
    return out


def contact_sums(dump, contacts, kn: float, progress=None) -> dict:
    """Per-frame sums (arrays over frames) of :func:`contact_terms` for a production dump and
    its contact dump, frames matched by step (frames of one without the other are skipped)."""
    rows = []
    cit = iter(contacts)
    c = next(cit, None)
    for frame in dump:
        while c is not None and c.step < frame.step:
            c = next(cit, None)
        if c is None:
            break
        if c.step != frame.step:
            continue
        rows.append(contact_terms(frame, c, kn))
        if progress is not None:
            progress(len(rows))
    if not rows:
        raise ParameterError("contacts", None, "no contact frame has the step of a production frame")
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def energy_from_sums(sums: dict, area: float) -> tuple[dict, dict]:
    """Dissipation rates per unit wall area and contact slips from per-frame sums, with
    block standard errors: ({name: mean}, {name: se})."""

    def q(s):
        out = {}
        nf = s["n_frames"]
        for kind in ("ff", "bottom", "top"):
            out[f"D_{kind}"] = (s[f"Dn_{kind}"] + s[f"Dt_{kind}"]) / (nf * area)
            out[f"Dn_{kind}"] = s[f"Dn_{kind}"] / (nf * area)
            out[f"Dt_{kind}"] = s[f"Dt_{kind}"] / (nf * area)
            out[f"W_{kind}"] = s[f"W_{kind}"] / (nf * area)
            out[f"contacts_{kind}"] = s[f"n_{kind}"] / nf
        out["D_total"] = out["D_ff"] + out["D_bottom"] + out["D_top"]
        out["W_total"] = out["W_ff"] + out["W_bottom"] + out["W_top"]
        for w in WALLS:
            with np.errstate(invalid="ignore", divide="ignore"):
                out[f"slip_{w}"] = s[f"slip_{w}"] / s[f"n_{w}"]
        return out

    blocks = {k: np.asarray(v, dtype=float) for k, v in sums.items()}
    blocks["n_frames"] = np.ones(len(next(iter(sums.values()))))
    total = {k: v.sum(axis=0) for k, v in blocks.items()}
    mean = {k: float(v) for k, v in q(total).items()}
    se = {k: float(v) for k, v in blocked_se(blocks, q).items()}
    return mean, se


def _series_estimate(x):
    e = estimate(np.asarray(x, dtype=float))
    return float(e.mean), float(e.se)


def wall_forces(rf) -> dict:
    """Production means of the wall forces per unit area and the power put in by the top
    wall, from walls.dat (rows from the production's first step on)."""

    if rf.walls is None:
        raise ParameterError("walls.dat", None, f"{rf.path} has no walls.dat: no power input to measure")
    col = read_columns(rf.walls)
    need = ("step", "Ftop_x", "Fbot_x", "vtop_x", "Fbot_y", "Ftop_y")
    missing = [c for c in need if c not in col]
    if missing:
        raise ParameterError("walls.dat", missing[0], f"{rf.walls} lacks the column (columns: {' '.join(col)})")
    step0 = rf.summary.get("step_production_begin")
    keep = col["step"] > step0 if step0 is not None else np.ones(len(col["step"]), dtype=bool)
    A = float(rf.summary.get("wall_area") or rf.scene.dem.wall_area)
    c = {k: v[keep] for k, v in col.items()}
    if not len(c["step"]):
        raise ParameterError("walls.dat", None, f"{rf.walls} has no row of the production")
    power = -c["Ftop_x"] * c["vtop_x"] / A
    return {"power_in": _series_estimate(power),
            "shear_bottom": _series_estimate(c["Fbot_x"] / A), "shear_top": _series_estimate(-c["Ftop_x"] / A),
            "normal_bottom": _series_estimate(-c["Fbot_y"] / A), "normal_top": _series_estimate(c["Ftop_y"] / A),
            "U_wall": _series_estimate(c["vtop_x"]), "area": A}


def first_layer(profiles, y0: float, delta_dem: float) -> dict:
    """nu, T, shear and normal stress of the bins within FIRST_LAYER of each theory boundary
    (y0: the lower boundary in the DEM frame; delta_dem: the DEM gap between the boundaries);
    means weighted by nu, with the bins' standard errors combined as independent."""
    yt = profiles.y - y0
    out = {}
    for w, mask in (("bottom", (yt >= 0) & (yt < FIRST_LAYER)),
                    ("top", (yt <= delta_dem) & (yt > delta_dem - FIRST_LAYER))):
        nu = profiles.nu[mask]
        wgt = nu / nu.sum() if nu.sum() > 0 else np.full(nu.shape, np.nan)
        layer = {"bins": int(mask.sum()), "thickness": FIRST_LAYER}
        names = ["nu", "T", "u"] + (["sigma_xy", "sigma_yy"] if profiles.has_stress else [])
        for name in names:
            v, e = getattr(profiles, name)[mask], profiles.se(name)[mask]
            if name == "nu":
                m, s = float(np.mean(v)), float(np.sqrt(np.sum(e * e)) / max(len(v), 1))
            else:
                ok = np.isfinite(v)
                m = float(np.sum(wgt[ok] * v[ok]) / np.sum(wgt[ok])) if ok.any() else math.nan
                s = float(np.sqrt(np.sum((wgt[ok] * e[ok]) ** 2)) / np.sum(wgt[ok])) if ok.any() else math.nan
            key = {"sigma_xy": "shear_stress", "sigma_yy": "normal_stress"}.get(name, name)
            if key == "shear_stress":
                m = -m   # s = -sigma_xy (the flow's shear stress, positive)
            layer[key] = _est(m, s)
        out[w] = layer
    return out


def profile_slip(profiles, y0: float, delta_dem: float, U: float) -> dict:
    """The mean velocity at the theory's boundary planes, relative to each wall (linear
    interpolation between bin centres; the standard error of the nearer bin)."""
    yt = profiles.y - y0
    ok = np.isfinite(profiles.u) & (profiles.nu > 1e-3)
    y, u, e = yt[ok], profiles.u[ok], profiles.se("u")[ok]
    out = {}
    for w, at in (("bottom", 0.0), ("top", delta_dem)):
        val = float(np.interp(at, y, u))
        se = float(e[np.argmin(np.abs(y - at))])
        out[w] = _est(val if w == "bottom" else U - val, se)
    return out


def eqs_11_12(model, nu: float, T: float, s: float, psi: float) -> dict:
    """Slip (Eq. 11) and flux into the flow (Eq. 12) at the wall for the DEM's nu, T and s.

    At fixed nu and s the model's slip scales as T^(1/2) and its wall dissipation as T^(3/2);
    with r = T / T_model(nu) the values are ``u_B r^(1/2)`` and ``s u_B r^(1/2) - D_B r^(3/2)``.
    NaN where the DEM's nu is at or above the model's nu_s (no state of the model there).
    """
    if not (0 < nu < model.nu_s and s > 0 and T > 0):   # outside the model (a crystallised layer)
        return {"slip": math.nan, "energy_flux": math.nan, "dissipation": math.nan,
                "slip_at_nu": math.nan, "energy_flux_at_nu": math.nan}
    (q, _, _), (uB, _, _) = model.bumpy_flux(nu, s, psi)
    D = s * uB - q
    r = T / float(model.temperature(nu))
    return {"slip": uB * r ** 0.5, "energy_flux": s * uB * r ** 0.5 - D * r ** 1.5,
            "dissipation": D * r ** 1.5, "slip_at_nu": uB, "energy_flux_at_nu": q, "T_model": T / r}


def _propagate(a, sa, b, sb):
    """Standard error of a - b or a + b for independent a and b."""
    return math.hypot(sa or 0.0, sb or 0.0)


def measure(rf, profiles, comparison, solution=None, model=None, progress=None) -> tuple[dict, dict]:
    """The ``walls`` and ``energy`` blocks of a BB run (module docstring).  ``comparison`` is
    the run's :class:`comparison.bb.compare.Comparison` (for the wall mapping and U)."""

    if rf.contacts is None:
        raise ParameterError("contacts.dump", None, f"{rf.path} has no contact dump: the walls block needs "
                             "the contact forces (a scene with [dem] stresses = true)")
    check_contact_header(rf.contacts)
    scene = rf.scene
    dump = FastDump(rf.dump, dt=rf.dt)
    frictional = bool(scene.mu) or bool(scene.dem and scene.dem.mu_wall)
    if frictional and not dump.has_spin:
        raise ParameterError("production.dump", None, f"{rf.path}: a frictional run's dump needs omegax omegay "
                             "omegaz for the dissipation at the contact points (its deck did not dump them; run it again)")
    kn = float(scene.dem.stiffness if scene.dem else 1e4)
    sums = contact_sums(dump, iter_contacts(rf.contacts), kn, progress)
    forces = wall_forces(rf)
    A = forces["area"]
    mean, se = energy_from_sums(sums, A)
    m = comparison.mapping
    y0 = m["theory_y0_in_dem"]
    delta_dem = comparison.dem["thickness"]
    U = comparison.U
    layer = first_layer(profiles, y0, delta_dem)
    pslip = profile_slip(profiles, y0, delta_dem, U)
    if model is None and solution is not None and getattr(solution, "_problem", None) is not None:
        model = solution._problem.model
    sol_flux = {}
    if solution is not None and getattr(solution, "Q", None) is not None and len(solution.Q):
        sol_flux = {"bottom": float(solution.Q[0]), "top": -float(solution.Q[-1])}
    sol_layer = {}
    if solution is not None and getattr(solution, "converged", False):
        dth = float(solution.thickness)
        for w, (lo, hi) in (("bottom", (0.0, FIRST_LAYER)), ("top", (dth - FIRST_LAYER, dth))):
            pr = solution.profile(np.linspace(lo, hi, 21))
            sol_layer[w] = {"nu": float(np.mean(pr["nu"])), "T": float(np.mean(pr["T"])),
                            "shear_stress": float(solution.stress_ratio), "normal_stress": 1.0}
    walls = {}
    for w in WALLS:
        s_mean, s_se = forces[f"shear_{w}"]
        slip, slip_se = mean[f"slip_{w}"], se[f"slip_{w}"]
        D, D_se = mean[f"D_{w}"], se[f"D_{w}"]
        Q = s_mean * slip - D
        Q_se = math.hypot(math.hypot(s_mean * (slip_se or 0.0), slip * (s_se or 0.0)), D_se or 0.0)
        nu1 = layer[w]["nu"]["mean"]
        T1 = layer[w]["T"]["mean"]
        th = eqs_11_12(model, nu1, T1, s_mean, scene.psi) if model is not None else {}
        walls[w] = {
            "slip": _est(slip, slip_se), "slip_profile": pslip[w],
            "energy_flux": _est(Q, Q_se), "dissipation": _est(D, D_se),
            "dissipation_normal": _est(mean[f"Dn_{w}"], se[f"Dn_{w}"]),
            "dissipation_tangential": _est(mean[f"Dt_{w}"], se[f"Dt_{w}"]),
            "contacts_per_area": mean[f"contacts_{w}"] / A,
            "shear_stress": _est(s_mean, s_se), "normal_stress": _est(*forces[f"normal_{w}"]),
            "first_layer": layer[w],
            "theory_slip": th.get("slip"), "theory_energy_flux": th.get("energy_flux"),
            "theory_dissipation": th.get("dissipation"),
            "theory_slip_at_nu": th.get("slip_at_nu"), "theory_energy_flux_at_nu": th.get("energy_flux_at_nu"),
            "solution_slip": float(getattr(solution, f"slip_{w}", math.nan)) if solution is not None else None,
            "solution_energy_flux": sol_flux.get(w),
            "solution_first_layer": sol_layer.get(w),
            "solution_shear_stress": float(solution.stress_ratio) if solution is not None else None,
        }
    P, P_se = forces["power_in"]
    Dt, Dt_se = mean["D_total"], se["D_total"]
    closure = (P - Dt) / P if P else math.nan
    closure_se = math.hypot(Dt_se or 0.0, (Dt / P) * (P_se or 0.0)) / P if P else math.nan
    energy = {
        "power_in": _est(P, P_se), "dissipation_total": _est(Dt, Dt_se),
        "dissipation_flow": _est(mean["D_ff"], se["D_ff"]),
        "dissipation_walls": {w: walls[w]["dissipation"] for w in WALLS},
        "work_check": _est(mean["W_total"], se["W_total"]),
        "closure": float(closure), "closure_se": float(closure_se),
        "closes": bool(abs(closure) <= max(0.03, 3 * closure_se)) if math.isfinite(closure) else False,
        "frames": int(len(next(iter(sums.values())))),
        "definition": "power_in = -F_x v_x of the top wall per unit area (walls.dat); dissipation per unit "
                      "area from the contacts: normal damping force x normal relative velocity, plus minus "
                      "tangential force x tangential relative velocity at the contact point (spins included); "
                      "work_check = minus every contact force x relative velocity (elastic parts included); "
                      "closure = (power_in - dissipation_total)/power_in",
    }
    return walls, energy


def _m(est, fmt=".4g"):
    if isinstance(est, dict):
        if est.get("mean") is None:
            return "-"
        return format_pm(est["mean"], est.get("se"), fmt)
    if est is None or (isinstance(est, float) and not math.isfinite(est)):
        return "-"
    return format(est, fmt)


def markdown(walls: dict | None, energy: dict | None) -> list[str]:
    """The walls block of a report: one table of both walls, the energy balance below it."""
    lines = ["## Walls and energy balance", ""]
    if not walls or "unavailable" in walls:
        why = (walls or {}).get("unavailable", "not measured (an older comparison.json)")
        return lines + [f"Not measured: {why}", ""]
    rows = [("slip, contact-weighted", "slip", None, "theory_slip", "solution_slip"),
            ("slip, profile at the boundary plane", "slip_profile", None, None, None),
            ("energy flux into the flow Q_B = s u_s - D_wall", "energy_flux", None, "theory_energy_flux",
             "solution_energy_flux"),
            ("dissipation at the wall D_wall", "dissipation", None, "theory_dissipation", None),
            ("shear stress at the wall s", "shear_stress", None, None, None),
            ("normal stress at the wall", "normal_stress", None, None, None),
            ("first layer nu", "first_layer", "nu", None, None),
            ("first layer T", "first_layer", "T", None, None),
            ("first layer shear stress", "first_layer", "shear_stress", None, None),
            ("first layer normal stress", "first_layer", "normal_stress", None, None)]
    lines += ["| quantity | bottom (DEM) | top (DEM) | Eqs. 11-12 at DEM nu, T, s (bottom / top) | "
              "theory solution |", "|---|---|---|---|---|"]
    for label, key, sub, th, sol in rows:
        b, t = walls["bottom"].get(key), walls["top"].get(key)
        if sub:
            b, t = (b or {}).get(sub), (t or {}).get(sub)
        eq = f"{_m(walls['bottom'].get(th))} / {_m(walls['top'].get(th))}" if th else ""
        so = f"{_m(walls['bottom'].get(sol))} / {_m(walls['top'].get(sol))}" if sol else ""
        if key == "first_layer":
            sb, st = (walls[w].get("solution_first_layer") or {} for w in WALLS)
            so = f"{_m(sb.get(sub))} / {_m(st.get(sub))}"
        elif key == "shear_stress":
            so = _m(walls["bottom"].get("solution_shear_stress"))
        lines.append(f"| {label} | {_m(b)} | {_m(t)} | {eq} | {so} |")
    lines += ["", "Units d, rho, p: velocities in (p/rho)^1/2, stresses in p, energy rates in p (p/rho)^1/2 "
              "per unit wall area. First layer: the profile bins within 1 d of the theory's boundary plane.", ""]
    if energy and "unavailable" not in energy:
        dw = energy["dissipation_walls"]
        verdict = "closes" if energy["closes"] else "does NOT close"
        lines += [f"Energy balance ({energy['frames']} frames): power in {_m(energy['power_in'])}; dissipation "
                  f"{_m(energy['dissipation_total'])} (flow-flow {_m(energy['dissipation_flow'])}, bottom wall "
                  f"{_m(dw['bottom'])}, top wall {_m(dw['top'])}); closure (power in - dissipation)/power in = "
                  f"{format_pm(energy['closure'], energy['closure_se'], '+.4f')}: {verdict} "
                  "(within 3 % or 3 standard errors).", ""]
    return lines
