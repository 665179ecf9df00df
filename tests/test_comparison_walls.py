"""The walls block: contact-weighted slip and contact dissipation of hand-made configurations,
Eqs. 11-12 at the DEM's own state, and the energy balance of a real short run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from comparison.bb import walls as W
from comparison.measure.reader import ContactFrame, Frame
from theory.model import Model

KN = 1.0e4


def _frame(atoms):
    """atoms: (id, type, x, y, z, vx, vy, vz[, wx, wy, wz])"""
    a = np.array([list(r) + [0.0] * (11 - len(r)) for r in atoms], dtype=float)
    n = len(a)
    return Frame(0, 100, None, np.zeros(3), np.array([10.0, 10.0, 10.0]), np.array([True, False, True]),
                 a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), np.full(n, 0.5), np.full(n, math.pi / 6),
                 a[:, 2:5], a[:, 5:8], a[:, 8:11])


def _contacts(frame, pairs, fn_extra=None, ft=None):
    """Contacts of the pairs (id1, id2) with the elastic normal force k_n overlap, plus extra
    normal force along the branch and a tangential force, both on id1."""
    pos = {int(i): p for i, p in zip(frame.ids, frame.pos)}
    id1 = np.array([p[0] for p in pairs])
    id2 = np.array([p[1] for p in pairs])
    b = np.array([pos[i] - pos[j] for i, j in pairs])
    r = np.linalg.norm(b, axis=1)
    n = b / r[:, None]
    fn = (KN * (1.0 - r) + (0.0 if fn_extra is None else np.asarray(fn_extra)))[:, None] * n
    ft = np.zeros_like(fn) if ft is None else np.asarray(ft, dtype=float)
    return ContactFrame(0, 100, id1, id2, fn + ft, b, (fn, ft))


def test_contact_weighted_slip_of_a_hand_made_configuration():
    # bottom wall spheres (type 2) at y = 0, top wall spheres (type 3) at y = 5 moving at 1.0;
    # flowing sphere 1 touches one bottom sphere, sphere 2 touches two, sphere 3 one top sphere
    f = _frame([(10, 2, 0.0, 0.0, 0.0, 0, 0, 0), (11, 2, 2.0, 0.0, 0.0, 0, 0, 0), (12, 2, 3.0, 0.0, 0.0, 0, 0, 0),
                (20, 3, 0.0, 5.0, 0.0, 1.0, 0, 0),
                (1, 1, 0.0, 0.99, 0.0, 0.3, 0, 0), (2, 1, 2.5, 0.86, 0.0, 0.1, 0, 0),
                (3, 1, 0.0, 4.02, 0.0, 0.8, 0, 0)])
    # ids in either order: the flowing sphere is put first
    c = _contacts(f, [(1, 10), (11, 2), (2, 12), (20, 3)])
    t = W.contact_terms(f, c, KN)
    assert t["n_bottom"] == 3 and t["n_top"] == 1 and t["n_ff"] == 0
    assert t["slip_bottom"] / t["n_bottom"] == pytest.approx((0.3 + 0.1 + 0.1) / 3, rel=1e-12)
    assert t["slip_top"] / t["n_top"] == pytest.approx(1.0 - 0.8, rel=1e-12)
    # purely elastic normal forces dissipate nothing
    assert t["Dn_bottom"] == pytest.approx(0.0, abs=1e-9) and t["Dt_top"] == 0.0


def test_normal_damping_and_rolling_contacts():
    # sphere 1 approaches bottom sphere 10 at 0.2 with a damping force 3.0 against the approach:
    # dissipation 3.0 * 0.2; sphere 2 rolls without sliding on sphere 11 (vx = 0.4,
    # omega_z = -0.4 / R): its contact point is at rest, so a tangential force does no work
    R = 0.5
    f = _frame([(10, 2, 0.0, 0.0, 0.0, 0, 0, 0), (11, 2, 3.0, 0.0, 0.0, 0, 0, 0),
                (1, 1, 0.0, 0.98, 0.0, 0.0, -0.2, 0.0), (2, 1, 3.0, 0.99, 0.0, 0.4, 0, 0, 0, 0, -0.4 / R)])
    c = _contacts(f, [(1, 10), (2, 11)], fn_extra=[3.0, 0.0], ft=[[0, 0, 0], [-0.7, 0, 0]])
    t = W.contact_terms(f, c, KN)
    assert t["Dn_bottom"] == pytest.approx(3.0 * 0.2, rel=1e-9)
    assert t["Dt_bottom"] == pytest.approx(0.0, abs=1e-12)
    # the same sphere sliding without spin: the friction force does work 0.7 * 0.4 against it
    f.omega[:] = 0.0
    assert W.contact_terms(f, c, KN)["Dt_bottom"] == pytest.approx(0.7 * 0.4, rel=1e-12)


def test_eqs_11_12_at_the_models_own_temperature_are_the_model():
    m = Model(e=0.7, epsilon=0.53, nu_s=0.587)
    nu, s, psi = 0.55, 0.4, math.pi / 4
    (q, _, _), (u, _, _) = m.bumpy_flux(nu, s, psi)
    at = W.eqs_11_12(m, nu, float(m.temperature(nu)), s, psi)
    assert at["slip"] == pytest.approx(u, rel=1e-12) and at["energy_flux"] == pytest.approx(q, rel=1e-12)
    # four times the temperature: slip doubles, wall dissipation grows eightfold
    # a first layer denser than nu_s (crystallised) has no state of the model
    assert math.isnan(W.eqs_11_12(m, 0.60, 0.01, s, psi)["energy_flux"])
    hot = W.eqs_11_12(m, nu, 4 * float(m.temperature(nu)), s, psi)
    assert hot["slip"] == pytest.approx(2 * u, rel=1e-12)
    assert hot["dissipation"] == pytest.approx(8 * (s * u - q), rel=1e-12)


SHORT = """name = "walls-energy"
case = "BB"
U = 1.0
H = 5.0
psi = "pi/4"

[dem]
wall_area = 25.0
max_time = 120.0
target_se = 0.001
"""


@pytest.mark.dem
@pytest.mark.slow
def test_energy_balance_closes_on_a_real_short_run(tmp_path, capsys):
    """A run of 125 spheres, 60 frames of production.  The contact estimate scatters a lot from
    frame to frame (a rate summed over a few hundred contacts, and the tangential springs'
    stored energy): 20 frames of 80 spheres leave the closure +-13 %, hence the length."""
    from comparison.bb.compare import compare_run
    from dem.cases import run
    from theory.kit.scene import Scene

    (tmp_path / "s.toml").write_text(SHORT)
    scene = Scene.load(tmp_path / "s.toml")
    summary = run(scene, tmp_path / "runs", np=1, progress=False)
    folder = tmp_path / "runs" / next(p.name for p in (tmp_path / "runs").iterdir())
    psis = summary["walls"]["psi_by_convention"]["bottom"]
    # by density: sin psi = 1/(2 (N/A)^(1/2)) of the spheres built (12 on 25 d^2: 46.2 degrees)
    n_over_a = summary["n_wall_bottom"] / (summary["Lx"] * summary["Lz"])
    assert set(psis) >= {"density", "spacing", "resting"}
    assert psis["density"] == pytest.approx(math.asin(0.5 / math.sqrt(n_over_a)), rel=1e-12)
    c = compare_run(folder, reader="numpy")
    e = c.energy
    assert e["frames"] >= 50
    # power in is s U from the wall forces: the summary's s/p (p = 1) times U
    assert e["power_in"]["mean"] == pytest.approx(summary["stress_ratio"]["mean"] * scene.U, rel=0.02)
    # in steady state the power in is dissipated in the contacts (a conservation law, not a fit)
    assert e["closure_se"] < 0.08
    assert abs(e["closure"]) <= max(0.03, 3 * e["closure_se"]), e
    for w in ("bottom", "top"):
        b = c.walls[w]
        assert set(b) >= {"slip", "energy_flux", "dissipation", "theory_slip", "theory_energy_flux"}
        assert b["dissipation"]["mean"] > 0 and b["slip"]["se"] > 0
        assert b["energy_flux"]["mean"] == pytest.approx(
            b["shear_stress"]["mean"] * b["slip"]["mean"] - b["dissipation"]["mean"], rel=1e-12)
    # the contract other tools read: compare --json carries walls and energy at the top
    from comparison.cli.main import main

    capsys.readouterr()
    assert main(["compare", str(folder), "--out", str(tmp_path / "cmp"), "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    for w in ("bottom", "top"):
        for k in ("slip", "energy_flux", "dissipation"):
            assert set(js["walls"][w][k]) == {"mean", "se"}
        assert isinstance(js["walls"][w]["theory_slip"], float) and isinstance(js["walls"][w]["theory_energy_flux"], float)
    assert set(js["energy"]["power_in"]) == {"mean", "se"} and set(js["energy"]["dissipation_total"]) == {"mean", "se"}
    assert js["energy"]["closure"] == pytest.approx(e["closure"], rel=1e-9)
