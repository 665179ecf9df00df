"""`shearband decompose`: the four solutions against the DEM and the split of the gap."""

from __future__ import annotations

from pathlib import Path

import pytest

from comparison.bb import decompose as D
from comparison.measure.extract import extract_run
from dem.runfolder import RunFolder
from theory import solve_scene
from comparison.cli.main import main

RUN = Path(__file__).parent / "data" / "comparison" / "run"


def _theory_walls(sol):
    """The slip and the flux into the flow of a solution at its own walls."""
    return (sol.slip_bottom, sol.slip_top), (float(sol.Q[0]), -float(sol.Q[-1]))


def test_imposing_the_theorys_own_walls_changes_nothing(monkeypatch):
    # with the paper's own slip and flux imposed, (c) must be (a): the walls' share of every
    # gap is zero and the bulk's is all of it
    rf = RunFolder.open(RUN)
    own = _theory_walls(solve_scene(rf.scene))
    monkeypatch.setattr(D, "measured_walls", lambda comparison, slip="contact": own)
    d = D.decompose_run(rf, profiles=extract_run(rf, bin_width=0.25))
    a, c = d["variants"]["paper"], d["variants"]["paper + DEM walls"]
    assert c["s/p"] == pytest.approx(a["s/p"], rel=1e-8)
    assert c["delta/d"] == pytest.approx(a["delta/d"], rel=1e-8)
    for q, x in d["split"]["paper"].items():
        assert x["walls_share"] == pytest.approx(0.0, abs=1e-6), q
        assert x["bulk_share"] == pytest.approx(1.0, abs=1e-6), q
    # without a model file the calibrated bulk is not available, not invented
    for name in ("calibrated", "calibrated + DEM walls"):
        assert d["variants"][name]["available"] is False and "model file" in d["variants"][name]["why"]
    assert "calibrated" not in d["split"]
    md = D.markdown([d])
    assert "not available" in md and "| paper | s/p |" in md


def test_split_by_hand():
    d = {"dem": {"s/p": 0.40, "delta/d": 9.0},
         "variants": {"paper": {"available": True, "s/p": 0.30, "delta/d": 10.0,
                                "distance": {q: 0.2 for q in D.QUANTITIES}},
                      "paper + DEM walls": {"available": True, "s/p": 0.35, "delta/d": 9.5,
                                            "distance": {q: 0.05 for q in D.QUANTITIES}},
                      "calibrated": {"available": False}, "calibrated + DEM walls": {"available": False}}}
    s = D.gap_shares(d)["paper"]
    # s/p gap (DEM - theory) 0.10 of which the DEM walls remove 0.05: half the walls', half the bulk's
    assert s["s/p"]["walls_share"] == pytest.approx(0.5) and s["s/p"]["bulk_share"] == pytest.approx(0.5)
    assert s["delta/d"]["gap"] == pytest.approx(-1.0) and s["delta/d"]["walls_share"] == pytest.approx(0.5)
    assert s["u/U (core)"]["walls_share"] == pytest.approx(0.75)


def test_a_run_without_measured_walls_is_one_line_exit_2(tmp_path, capsys):
    # the fixture's dump has no spins, so its frictional walls cannot be measured
    rc = main(["decompose", str(RUN), "--out", str(tmp_path)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "walls" in err[0]


def test_a_model_file_of_the_papers_own_forms_gives_the_papers_solutions(monkeypatch, tmp_path):
    # (b) and (d) come from the model file; with the paper's own forms they are (a) and (c)
    from theory.model import F0Paper, G0Paper
    from theory.modelfile import dumps, load, mapping

    rf = RunFolder.open(RUN)
    s = rf.scene
    f = tmp_path / "model.toml"
    f.write_text(dumps(mapping(s.e, s.epsilon, G0Paper(s.nu_s), F0Paper())))
    spec = load(f)
    walls = ((0.05, 0.06), (0.01, -0.002))
    monkeypatch.setattr(D, "measured_walls", lambda comparison, slip="contact": walls)
    d = D.decompose_run(rf, spec.model(), profiles=extract_run(rf, bin_width=0.25), model_name=str(f))
    v = d["variants"]
    assert all(v[n]["available"] for n in D.VARIANTS if n != "calibrated + wall law")
    assert not v["calibrated + wall law"]["available"] and "no wall law" in v["calibrated + wall law"]["why"]
    assert v["calibrated"]["s/p"] == pytest.approx(v["paper"]["s/p"], rel=1e-8)
    assert v["calibrated + DEM walls"]["s/p"] == pytest.approx(v["paper + DEM walls"]["s/p"], rel=1e-8)
    # the imposed slips are the solution's slips
    assert v["paper + DEM walls"]["slip"] == pytest.approx(list(walls[0]), rel=1e-10)
    assert set(d["split"]) == {"paper", "calibrated"}


def test_the_wall_law_variant_is_the_calibrated_bulk_solved_with_the_law(monkeypatch):
    from theory import solve
    from theory.model import Model
    from theory.walllaw import PowerLawWall

    rf = RunFolder.open(RUN)
    s = rf.scene
    model = Model(s.e, s.epsilon, s.nu_s)
    law = PowerLawWall(3.0, 0.5, 1.0, 0.8)
    monkeypatch.setattr(D, "measured_walls", lambda comparison, slip="contact": ((0.05, 0.06), (0.01, -0.002)))
    d = D.decompose_run(rf, model, profiles=extract_run(rf, bin_width=0.25), model_name="m", wall_law=law)
    v = d["variants"]["calibrated + wall law"]
    want = solve(s.case, s.U, psi=s.psi, H=s.H, model=model, wall_law=law)
    assert v["available"] and v["s/p"] == pytest.approx(want.stress_ratio, rel=1e-10)
    assert v["slip"] == pytest.approx([want.slip_bottom, want.slip_top], rel=1e-10)
