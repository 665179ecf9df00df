"""Case SS (homogeneous simple shear): scene checks, the golden deck, the harness's sums by hand,
and tiny LAMMPS runs (marked dem) against LAMMPS's own compute pressure."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from dem import order, run
from dem.ss import deck as ss_deck, frames as ss_analysis, policy as ss_run, summary as ss_summary
from dem.runfolder import read_table
from theory.kit.errors import ParameterError
from theory.kit.scene import MIN_SS_SPHERES, Scene

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "data" / "ss"


def ss(**kw) -> Scene:
    dem = kw.pop("dem", {})
    return Scene.from_mapping({"case": "SS", "I": 0.1, "mu": 0.5, **kw, "dem": dem})


# ---------------------------------------------------------------------------- scenes
@pytest.mark.parametrize("extra,key", [
    ({"psi": "pi/4"}, "psi"), ({"H": 10.0}, "H"), ({"U": 1.0}, "U"), ({"nu": 0.58}, "nu"), ({"Q": 1}, "Q"),
    ({"I": 0.0}, "I"), ({"I": -0.1}, "I"), ({"I": 2.0}, "I"),
    ({"dem": {"n_spheres": MIN_SS_SPHERES - 1}}, "n_spheres"), ({"dem": {"wall_area": 100.0}}, "wall_area"),
])
def test_bad_ss_scenes_are_one_line_errors(extra, key):
    with pytest.raises(ParameterError) as err:
        ss(**extra)
    assert key in str(err.value) and "\n" not in str(err.value)


def test_ss_scene_carries_only_what_ss_uses_and_round_trips(tmp_path):
    s = ss(dem={"n_spheres": 500, "seed": 3})
    assert s.U is None and s.psi is None and s.H is None and s.I == 0.1
    assert set(s.physics()) == {"case", "I", "e", "epsilon", "nu_s", "mu", "dem"}
    assert set(s.physics()["dem"]) == {"n_spheres", "stiffness", "timestep", "seed", "target_se", "max_strain",
                                       "max_time"}
    f = tmp_path / "s.toml"
    f.write_text(s.to_toml())
    assert Scene.load(f).hash == s.hash
    # frictionless: epsilon = e; a BB scene's identity is untouched by the new key
    assert ss(mu=0.0, nu_s=0.636).epsilon == 0.7
    assert "I" not in Scene.from_mapping({"case": "BB", "U": 1.0}).physics()


def test_shipped_ss_scenes_cover_the_sets():
    for tag, mu in (("mu05", 0.5), ("mu01", 0.1), ("mu0", 0.0)):
        scenes = [Scene.load(f) for f in sorted((ROOT / "inputs").glob(f"ss-{tag}-i*.toml"))]
        I = sorted(s.I for s in scenes)
        assert len(I) >= 7 and I[0] == 0.01 and I[-1] == 0.5, (tag, I)
        assert all(s.mu == mu and s.case == "SS" and s.dem.n_spheres == 1000 for s in scenes)


@pytest.mark.parametrize("args", [
    ["--case", "SS", "--I", "0", "--mu", "0.5"],
    ["--case", "SS", "--I", "0.1", "--psi", "pi/4"],
    ["--case", "SS", "--I", "0.1", "--n-spheres", "20"],
    ["--case", "SS", "--I", "0.1", "--wall-area", "30"],
])
def test_cli_bad_ss_input_exits_2_with_one_line(args, tmp_path):
    r = subprocess.run([sys.executable, "-m", "comparison.cli.main", "dem", "run", *args, "--out", str(tmp_path)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())


# ---------------------------------------------------------------------------- deck
def test_golden_ss_deck():
    """The rendered deck is pinned (tests/data/ss/make_golden.py writes it on purpose)."""
    sys.path.insert(0, str(GOLDEN))
    try:
        from make_golden import SCENE
    finally:
        sys.path.pop(0)
    text = ss_deck.render_deck(ss_deck.plan(Scene.from_mapping(SCENE)))
    assert text == (GOLDEN / "deck.in").read_text()


def test_deck_numbers():
    p = ss_deck.plan(ss(I=0.2, dem={"n_spheres": 300}))
    assert p.gamma_dot == 0.2 and p.n == 300
    assert p.L_prep ** 3 * p.nu_prep == pytest.approx(300 * math.pi / 6)
    assert p.n_seg % p.n_row == 0 and p.n_dump % p.n_row == 0 and p.n_prep % p.n_seg == 0
    assert p.n_row * p.dt <= min(ss_deck.T_ROW, ss_deck.S_ROW / 0.2) * 1.5
    text = ss_deck.render_deck(p)
    assert "xy variable v_xy_change v_xy_rate y variable v_ly_change v_ly_rate" in text
    assert "remap v" in text and "boundary        p p p" in text and "wall" not in text.lower().replace("wall time", "")
    assert "linear_history ${kt}" in text
    frictionless = ss_deck.render_deck(ss_deck.plan(ss(mu=0.0, nu_s=0.636)))
    assert "linear_nohistory 0.0 0.0" in frictionless and "linear_history" not in frictionless


# ---------------------------------------------------------------------------- sums by hand
def _frame(pos, vel, box):
    pos, vel = np.asarray(pos, float), np.asarray(vel, float)
    b = {"xlo": 0.0, "ylo": 0.0, "zlo": 0.0, "xy": 0.0, **box}
    b["volume"] = b["lx"] * b["ly"] * b["lz"]
    return {"step": 0, "box": b, "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2],
            "vx": vel[:, 0], "vy": vel[:, 1], "vz": vel[:, 2], "mass": np.full(len(pos), math.pi / 6)}


def test_kinetic_stress_and_temperature_by_hand():
    box = {"lx": 4.0, "ly": 2.0, "lz": 5.0}
    gd = 0.5
    # two spheres on the streaming profile u_x = gd y, plus peculiar velocities (+-0.1, 0.2, 0)
    f = _frame([[1, 0.5, 1], [2, 1.5, 3]], [[gd * 0.5 + 0.1, 0.2, 0], [gd * 1.5 - 0.1, 0.2, 0]], box)
    k = ss_analysis.kinetic_stress(f, gd)
    m, V = math.pi / 6, 40.0
    assert k[0, 0] == pytest.approx(2 * m * 0.01 / V)
    assert k[1, 1] == pytest.approx(2 * m * 0.04 / V)
    assert k[0, 1] == pytest.approx(m * (0.1 * 0.2 - 0.1 * 0.2) / V)
    # about the local mean (the common drift 0.2 in y removed): only the +-0.1 in x remains
    assert ss_analysis.temperature(f, gd) == pytest.approx(0.01 / 3)


def test_contact_stress_by_hand():
    c = {"fn_x": np.array([1.0]), "fn_y": np.array([2.0]), "fn_z": np.array([0.0]),
         "ft_x": np.array([0.5]), "ft_y": np.array([0.0]), "ft_z": np.array([0.0]),
         "bx": np.array([0.6]), "by": np.array([0.8]), "bz": np.array([0.0])}
    s = ss_analysis.contact_stress(c, 10.0)
    assert s[0, 1] == pytest.approx(0.6 * 2.0 / 10) and s[1, 0] == pytest.approx(0.8 * 1.5 / 10)


def _linear_frames(n, gd, ly, band=False, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        y = rng.uniform(0, ly, 800)
        u = gd * y if not band else np.where(y < ly / 2, 0.0, gd * ly)  # all the shear in one plane
        vel = np.column_stack([u + rng.normal(0, 0.01, 800), rng.normal(0, 0.01, (800, 2))])
        out.append(_frame(np.column_stack([rng.uniform(0, 8, 800), y, rng.uniform(0, 8, 800)]), vel,
                          {"lx": 8.0, "ly": ly, "lz": 8.0}))
    return out


def test_banding_flags_a_band_and_passes_a_linear_profile():
    gd, ly = 0.1, 8.0
    ok = ss_analysis.banding(_linear_frames(20, gd, ly), gd, 10)
    assert not ok["banded"] and ok["worst_max_residual"] < 0.02
    assert all(abs(s - 1) < 0.02 for s in ok["slope_over_gamma_dot"])
    bad = ss_analysis.banding(_linear_frames(20, gd, ly, band=True), gd, 10)
    assert bad["banded"] and bad["banded_blocks"] == 2


def test_crystal_order_in_a_tilted_box():
    """fcc in a triclinic box whose tilt is one lattice period: every sphere solid-like, Q6 of fcc
    (0.575, Steinhardt et al. 1983); random positions are not solid-like."""
    a = math.sqrt(2.0)  # fcc with nearest neighbours 1 apart
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]) * a
    cells = np.array([[i, j, k] for i in range(4) for j in range(4) for k in range(4)]) * a
    pos = (cells[:, None, :] + basis[None, :, :]).reshape(-1, 3)
    box = {"lx": 4 * a, "ly": 4 * a, "lz": 4 * a, "xy": a}
    # the cell edge b = (a, 4a, 0) is a lattice vector: the tilted periodic cell holds the same crystal
    q6, solid = order.solid_fraction_triclinic(pos, box)
    assert q6 == pytest.approx(0.575, abs=0.002) and solid == 1.0
    rng = np.random.default_rng(1)
    q6r, solid_r = order.solid_fraction_triclinic(rng.uniform(0, 4 * a, (256, 3)), {**box, "xy": 0.0})
    assert solid_r < 0.1


def test_ratio_estimate_is_the_ratio_of_the_means():
    rng = np.random.default_rng(2)
    den = 1.0 + 0.2 * rng.normal(size=4000)
    num = 0.4 * den + 0.02 * rng.normal(size=4000)
    e = ss_run.ratio_estimate(num, den)
    assert e["mean"] == pytest.approx(num.mean() / den.mean())
    # independent samples: the delta-method error of a ratio, (0.02 / <den>) / sqrt(n)
    assert e["se"] == pytest.approx(0.02 / math.sqrt(4000), rel=0.15)


def test_stop_reason_names_the_limit_that_ended_production():
    """Production ends at the target error, or at the shorter of max_strain/gamma_dot and
    max_time: the summary names which (here max_time = 50 at gamma_dot = 0.1 ends it before
    max_strain = 20, at t = 200)."""
    sp = {"mean": 0.4, "se": 0.04}
    assert ss_summary.production_stop_reason(sp, ss_deck.plan(ss(dem={"max_time": 50.0}))) == "max_time"
    assert ss_summary.production_stop_reason(sp, ss_deck.plan(ss(dem={"max_time": 500.0}))) == "max_strain"
    assert ss_summary.production_stop_reason(sp, ss_deck.plan(ss())) == "max_strain"
    done = {"mean": 0.4, "se": 0.001}
    assert ss_summary.production_stop_reason(done, ss_deck.plan(ss(dem={"max_time": 50.0}))) == "target_se"


# ---------------------------------------------------------------------------- LAMMPS
TINY = {"I": 0.3, "dem": {"n_spheres": 200, "target_se": 0.03, "max_strain": 4.0, "seed": 11}}


@pytest.fixture(scope="module", params=[0.5, 0.0], ids=["frictional", "frictionless"])
def tiny_ss(request, tmp_path_factory):
    mu = request.param
    scene = Scene.from_mapping({"case": "SS", "name": "tiny-ss", "mu": mu, **({"nu_s": 0.636} if mu == 0 else {}),
                                **TINY})
    out = tmp_path_factory.mktemp("ss")
    summary = run(scene, out, np=1, progress=False)
    return scene, out / f"tiny-ss-{scene.short_hash}", summary


@pytest.mark.dem
@pytest.mark.long
def test_tiny_ss_runs_homogeneous_at_the_imposed_pressure(tiny_ss):
    scene, folder, s = tiny_ss
    assert s["case"] == "SS" and s["complete"] and (folder / "summary.json").exists()
    for key in ("stress_ratio", "volume_fraction", "inertial_number", "temperature", "pressure_measured",
                "shear_rate"):
        assert math.isfinite(s[key]["mean"]) and s[key]["se"] >= 0, key
    p = s["pressure_measured"]
    assert 0 < p["se"] < 0.1 and abs(p["mean"] - 1.0) < 3 * p["se"], p
    # the velocity profile is linear with the imposed slope, block by block
    r = s["regime"]
    assert not r["banded"] and r["overlap_ok"] and not r["crystallised"] and r["steady_detected"]
    slope = s["shear_rate"]["profile_slope"]
    assert s["shear_rate"]["mean"] == 0.3 and abs(slope["mean"] - 0.3) < max(3 * slope["se"], 0.03)
    assert s["inertial_number"]["mean"] == pytest.approx(0.3 / math.sqrt(p["mean"]), rel=1e-9)
    assert 0.05 < s["stress_ratio"]["mean"] < 0.8 and 0.4 < s["volume_fraction"]["mean"] < 0.64
    # the temperature from LAMMPS (temp/deform) and from the dumps' velocities agree
    assert s["temperature"]["from_dumps"] == pytest.approx(s["temperature"]["mean"], rel=0.2)
    assert json.loads((folder / "summary.json").read_text()) == json.loads(json.dumps(s))


@pytest.mark.dem
@pytest.mark.long
def test_harness_stress_equals_lammps_compute_pressure(tiny_ss):
    """Kinetic (about the streaming profile) plus contact virial, summed by the harness from the
    dumps, is LAMMPS's compute pressure at the same steps, every component including xy.

    Not to the last digit: compute pressure tallies the forces of the force computation, which
    damp with the half-step velocities v(n + 1/2) of velocity Verlet; pair/local recomputes them
    at the end of the step with v(n + 1) (and the tangential spring after its update).  That moves
    each component by up to 0.35 % of P_yy on these runs; the bound is 1 %.  A contact counted
    twice across a periodic boundary or a missing tangential force would break it (each is
    10 % or more of a component).  The kinetic part (1 - 2 % of P_yy here) is checked on its own
    through the temperature, a kinetic sum alone, which agrees to 3e-5 (the box's y dilation
    enters LAMMPS's drift correction slightly differently)."""
    scene, folder, s = tiny_ss
    press = read_table(folder / "press.dat", ss_deck.PRESS_COLUMNS)
    rows = {int(r[0]): r for r in press}
    frames = ss_analysis.stress_frames(folder, scene.I, {k: r[8] for k, r in rows.items()})
    assert len(frames) >= 1
    idx = {"Pxx": (0, 0), "Pyy": (1, 1), "Pzz": (2, 2), "Pxy": (0, 1), "Pxz": (0, 2), "Pyz": (1, 2)}
    for f in frames:
        row = rows[f["step"]]
        pyy = row[ss_deck.PRESS_COLUMNS.index("Pyy")]
        for k, (a, b) in idx.items():
            lmp = row[ss_deck.PRESS_COLUMNS.index(k)]
            assert abs(f["total"][a, b] - lmp) < 0.01 * pyy, (f["step"], k, f["total"][a, b], lmp)
        assert f["kinetic"][1, 1] > 0.005 * pyy  # the kinetic part is there
        assert f["temperature"] == pytest.approx(row[7], rel=1e-4)
        # the shear stress has the sign of shear along +x with height: P_xy < 0
        assert f["total"][0, 1] < 0


@pytest.mark.dem
@pytest.mark.long
def test_ss_resumes_from_its_last_restart(tiny_ss, tmp_path):
    scene, folder, s = tiny_ss
    import shutil

    copy = tmp_path / folder.name
    shutil.copytree(folder, copy)
    (copy / "summary.json").unlink()
    s2 = run(scene, tmp_path, np=1, progress=False)
    assert s2["resumed"] == 1 and s2["complete"]
    rows = read_table(copy / "ss.dat", ss_deck.SS_COLUMNS)
    assert np.all(np.diff(rows[:, 0]) > 0) and len(set(np.diff(rows[:, 0]))) == 1


def test_slurm_array_of_ss_scenes_runs_the_dem(tmp_path):
    from comparison.pipeline.cluster import write_slurm

    files = write_slurm([ROOT / "inputs" / "ss-mu05-i0.1.toml", ROOT / "inputs" / "ss-mu0-i0.1.toml"], tmp_path)
    array = (tmp_path / "array.sh").read_text()
    assert '"$SHEARBAND" dem run "${SCENES[$i]}" --out "${REPORTS[$i]}" --exact-out' in array
    assert '"$SHEARBAND" validate' not in array.split("SCENES=(")[1]
    assert len(files) == 5
    with pytest.raises(ParameterError):
        write_slurm([ROOT / "inputs" / "ss-mu05-i0.1.toml", ROOT / "inputs" / "sweep-bb-h10-u1.toml"], tmp_path / "x")


def test_shear_ends_only_when_the_controller_has_settled():
    """Two windows of 0.5 strain agree in s/p and nu, but P_yy is still 5 % below p (the box
    compacting): not steady; at p it is."""
    rng = np.random.default_rng(3)
    t = np.linspace(0, 20, 2001)
    win = 5.0
    noise = 0.02 * rng.normal(size=len(t))
    assert not ss_run.pressure_settled(t, 0.95 + noise, 5.0, win)
    assert ss_run.pressure_settled(t, 1.0 + noise, 5.0, win)


def _controlled_shear(seed: int, strain: float, x0: float = 0.0, stiffness: float = 10.0):
    """ss.dat-like rows (every 0.005 strain at gamma_dot = 0.1) and nu under the deck's height
    controller, d ln L_y/d gamma = GAIN clip(P_yy - 1, -1, 1): P_yy = 1 - stiffness x + noise
    (correlated over 5 rows) with x = ln(L_y/L_y steady), nu = 0.58 exp(-x); s/p 0.4 with
    white noise.  x0 > 0: the box starts 5 % too tall and compacts."""
    rng = np.random.default_rng(seed)
    dg, n = 0.005, round(strain / 0.005)
    phi = math.exp(-1.0 / 5.0)
    x, xi = x0, 0.0
    pyy, nu = np.empty(n), np.empty(n)
    for k in range(n):
        xi = phi * xi + math.sqrt(1 - phi * phi) * 0.15 * rng.standard_normal()
        pyy[k] = 1.0 - stiffness * x + xi
        x += ss_deck.GAIN * dg * min(1.0, max(-1.0, pyy[k] - 1.0))
        nu[k] = 0.58 * math.exp(-x)
    ser = {"step": np.arange(1, n + 1) * 10.0, "t": np.arange(1, n + 1) * dg / 0.1, "Pyy": pyy,
           "Pxy": -(0.4 + 0.01 * rng.standard_normal(n)) * pyy}
    return ser, nu


def _steady_strain(ser, nu, **kw):
    """The strain at which the SS policy ends shear (boundaries every 20 rows), or None."""
    p = types.SimpleNamespace(gamma_dot=0.1, dem=None)
    scan = None
    for step in ser["step"][19::20]:
        d = ss_run.decide(ser, nu, int(step), "shear", {"shear": (0, 0.0)}, ss_run.window(p), p, 0, 0, scan, **kw)
        scan = d["scan_from"]
        if d["steady"]:
            return d["t_now"] * p.gamma_dot
    return None


def test_steady_under_the_wandering_controller_within_a_few_windows_and_not_in_compaction():
    """nu under the integral height controller wanders over strains of order 1/GAIN, 10 times
    its blocking error within a window of 0.5 strain: with the controller's wander as the floor
    of its error a steady run ends shear at its first pairs of windows (blocking alone keeps it
    waiting until two windows agree by chance), and a box that still compacts (P_yy 0.6-0.9,
    nu 0.552 -> 0.577 over the first 2 strains) is refused until it has settled."""
    for seed in range(8):
        ser, nu = _controlled_shear(seed, 4.0)
        assert _steady_strain(ser, nu) <= 1.5, seed
        ser, nu = _controlled_shear(seed, 6.0, x0=0.05)
        assert _steady_strain(ser, nu) >= 2.0, seed


def test_resume_passes_over_a_restart_with_its_box_flip_pending(tmp_path):
    """A restart file of shear or production at which fix deform's box flip is pending (the
    index carries flip_pending=1) is not resumed exactly (dem.ss_deck.resumable): the harness
    resumes from the one before it; the others, and preparation's, are."""
    from dem.runfolder import RunFolder

    p = ss_deck.plan(ss())
    (tmp_path / "restart").mkdir()
    lines = [f"SHEARBAND restart {p.n_prep} prep",
             f"SHEARBAND restart {p.n_prep + p.n_seg} shear pyy_restart=1.0 flip_pending=0",
             f"SHEARBAND restart {p.n_prep + 2 * p.n_seg} prod pyy_restart=0.5 flip_pending=1"]
    (tmp_path / "restart" / "index.txt").write_text("".join(f"{ln}\n" for ln in lines))
    for k in range(3):
        (tmp_path / "restart" / f"step.{p.n_prep + k * p.n_seg}.restart").write_text("x")
    restarts = RunFolder(tmp_path).restarts()
    assert restarts[2].carry == {"pyy_restart": "0.5", "flip_pending": "1"}
    assert [ss_deck.resumable(p, r.step, r.phase, r.carry) for r in restarts] == [True, True, False]
    assert 'flip_pending=$(abs(xy*(1.0/lx))>0.5:%.0f)' in ss_deck.render_deck(p)
