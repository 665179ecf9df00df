"""Binning on tiny systems whose answers are computed by hand."""

import math

import numpy as np
import pytest

pytest.importorskip("MDAnalysis")

from theory.kit.errors import NotComputedError
from comparison.measure.extract import Extraction, extract
from comparison.measure.slabs import make_edges, segment_slab_fractions, sphere_slab_volumes
from synthetic import write_contacts, write_dump
from theory.kit.errors import ParameterError


# ---------------------------------------------------------------------- geometry by hand
def test_sphere_slab_volumes_by_hand():
    # unit sphere at y = 0: the half above 0 is 2 pi/3; the slab [0.5, 1] holds a cap of height
    # 1/2: pi h^2 (3R - h)/3 = pi (1/4)(5/2)/3 = 5 pi/24
    edges = np.array([-1.0, -0.5, 0.0, 0.5, 1.0, 1.5])
    rows, bins, vol, out = sphere_slab_volumes([0.0], [1.0], edges)
    got = np.zeros(5)
    np.add.at(got, bins, vol)
    cap = 5 * math.pi / 24
    np.testing.assert_allclose(got, [cap, 2 * math.pi / 3 - cap, 2 * math.pi / 3 - cap, cap, 0.0], rtol=1e-14)
    assert out[0] == pytest.approx(0.0, abs=1e-15)


def test_sphere_slab_volume_against_quadrature():
    from scipy.integrate import quad

    edges = make_edges(0.0, 3.0, 0.25)
    yc, r = 1.37, 0.61
    rows, bins, vol, out = sphere_slab_volumes([yc], [r], edges)
    for b, v in zip(bins, vol):
        a0, a1 = max(edges[b], yc - r), min(edges[b + 1], yc + r)
        ref = quad(lambda y: math.pi * (r * r - (y - yc) ** 2), a0, a1)[0]
        assert v == pytest.approx(ref, rel=1e-12)
    # a sphere sticking out of the edges: the missing part is reported, not lost silently
    rows, bins, vol, out = sphere_slab_volumes([0.2], [0.5], edges)
    assert out[0] == pytest.approx(math.pi * 0.3**2 * (1.5 - 0.3) / 3, rel=1e-12)


def test_segment_fractions_by_hand():
    edges = make_edges(0.0, 2.0, 0.25)
    rows, bins, frac = segment_slab_fractions([0.9], [0.1], edges)
    assert list(bins) == [0, 1, 2, 3]
    np.testing.assert_allclose(frac, np.array([0.15, 0.25, 0.25, 0.15]) / 0.8, rtol=1e-14)
    rows, bins, frac = segment_slab_fractions([0.6], [0.6], edges)      # parallel to the slabs
    assert list(bins) == [2] and frac[0] == 1.0


# ---------------------------------------------------------------------- helpers
BOX_LO, BOX_HI = (0.0, 0.0, 0.0), (4.0, 6.0, 2.0)     # area 8 normal to y


def _uniform_positions(rng, n, y_lo, y_hi):
    """``n`` sphere centres drawn uniformly in [0, 4] x [y_lo, y_hi] x [0, 2] (x, then y, then z)."""
    return np.column_stack([rng.uniform(0, 4, n), rng.uniform(y_lo, y_hi, n), rng.uniform(0, 2, n)])


def _noisy_shear_frames(rng, n_frames, n, y_range, gamma, sigma, step=1):
    """Frames of ``n`` spheres (:func:`_uniform_positions`) moving with v = (gamma y, 0, 0) plus
    N(0, sigma^2) in each component; frame k at step ``step * k``."""
    frames = []
    for k in range(n_frames):
        pos = _uniform_positions(rng, n, *y_range)
        vel = np.column_stack([gamma * pos[:, 1], np.zeros(n), np.zeros(n)]) + rng.normal(0, sigma, (n, 3))
        frames.append({"step": step * k, "pos": pos, "vel": vel})
    return frames


def _write(tmp_path, frames, name="a.dump", **kw):
    path = tmp_path / name
    write_dump(path, frames, lo=BOX_LO, hi=BOX_HI, **kw)
    return path


def _two_still_spheres(tmp_path):
    """Two spheres at rest, one above the other, at steps 0 and 10: the frames and their dump."""
    frames = [{"step": s, "pos": [[1, 2, 1], [1, 3, 1]], "vel": [[0, 0, 0]] * 2} for s in (0, 10)]
    return frames, _write(tmp_path, frames)


def test_results_before_run(tmp_path):
    p = _write(tmp_path, [{"step": 0, "pos": [[1, 3, 1]], "vel": [[0, 0, 0]]}])
    ex = Extraction(p, bin_width=0.5)
    with pytest.raises(NotComputedError, match="call run"):
        ex.results
    assert "bin_width=0.5" in repr(ex)
    with pytest.raises(ParameterError, match="bin_width"):
        Extraction(p, bin_width=-1)
    with pytest.raises(ParameterError, match="axis"):
        Extraction(p, axis="w")


def test_volume_fraction_of_one_sphere(tmp_path):
    # one sphere of d = 1 at y = 3.1 spans 2.6..3.6: in slabs [2.5, 3), [3, 3.5), [3.5, 4) it has a
    # cap of height 0.4, a zone between heights 0.4 and 0.9, and a cap of height 0.1
    p = _write(tmp_path, [{"step": 0, "pos": [[1, 3.1, 1]], "vel": [[2, 0, 0]]}])
    prof = extract(p, bin_width=0.5)
    vslab = 8 * 0.5
    cap = lambda h: math.pi * h * h * (1.5 - h) / 3               # cap of height h, R = 1/2
    i = np.searchsorted(prof.edges, 2.5)
    np.testing.assert_allclose(prof.nu[i: i + 3] * vslab, [cap(0.4), cap(0.9) - cap(0.4), cap(0.1)],
                               rtol=1e-13)
    assert prof.nu.sum() * vslab == pytest.approx(math.pi / 6, rel=1e-13)
    np.testing.assert_allclose(prof.u[i: i + 3], 2.0)
    assert prof.n[np.searchsorted(prof.edges, 3.0)] == pytest.approx(1 / vslab)   # centre count


def test_mean_volume_fraction_is_particle_volume_over_box(tmp_path):
    rng = np.random.default_rng(3)
    frames = []
    for k in range(4):
        pos = _uniform_positions(rng, 30, 0.6, 5.4)
        frames.append({"step": k, "pos": pos, "vel": rng.normal(size=(30, 3)), "radius": 0.5})
    prof = extract(_write(tmp_path, frames), bin_width=0.3)
    inside = (prof.edges[:-1] >= 0) & (prof.edges[1:] <= 6.0 + 1e-12)
    # the bins span the box exactly where edges are inside it
    box_bins = prof.nu_all[inside]
    covered = inside.sum() * 0.3
    assert covered == pytest.approx(6.0)
    assert box_bins.mean() == pytest.approx(30 * math.pi / 6 / (4 * 6 * 2), rel=1e-12)
    assert prof.particle_volume() == pytest.approx(30 * math.pi / 6, rel=1e-12)


def _shear_frames(gamma, fluct, n_frames=3, seed=0):
    """Pairs of spheres at the same heights, v = (gamma y, 0, 0) +- fluct: the local mean is
    exactly gamma y, so T = |fluct|^2/3 in every bin, whatever the bins."""
    rng = np.random.default_rng(seed)
    frames = []
    for k in range(n_frames):
        y = rng.uniform(1.0, 5.0, 40)
        x = rng.uniform(0, 4, 40)
        z = rng.uniform(0, 2, 40)
        pos = np.concatenate([np.column_stack([x, y, z]), np.column_stack([(x + 2) % 4, y, (z + 1) % 2])])
        base = np.column_stack([gamma * y, 0 * y, 0 * y])
        vel = np.concatenate([base + fluct, base - fluct])
        frames.append({"step": 10 * k, "pos": pos, "vel": vel})
    return frames


def test_uniform_shear_temperature_about_local_mean(tmp_path):
    gamma, c = 0.8, np.array([0.03, -0.02, 0.01])
    prof = extract(_write(tmp_path, _shear_frames(gamma, c)), bin_width=0.25, block_frames=1)
    T_hand = (c @ c) / 3
    ok = prof.nu > 0.05
    np.testing.assert_allclose(prof.T[ok], T_hand, rtol=1e-9)
    # kinetic stress: rho_bin * c_a c_b, rho_bin = mass density in the slab = nu (rho = 1)
    np.testing.assert_allclose(prof.sigma_kin[ok, 0, 1], prof.nu[ok] * c[0] * c[1], rtol=1e-9)
    np.testing.assert_allclose(prof.sigma_kin[ok, 1, 1], prof.nu[ok] * c[1] ** 2, rtol=1e-9)
    # the mean velocity is the shear profile (volume-weighted: gamma times the weighted height)
    assert np.all(np.abs(prof.u[ok] - gamma * prof.y[ok]) < gamma * 0.5)


def test_temperature_ignores_a_uniform_drift(tmp_path):
    c = np.array([0.1, 0.2, 0.3])
    prof = extract(_write(tmp_path, _shear_frames(0.0, c)), bin_width=0.5)
    fr = _shear_frames(0.0, c)
    for f in fr:
        f["vel"] = f["vel"] + [50.0, 0, 0]          # the mean dwarfs the fluctuation
    prof2 = extract(_write(tmp_path, fr, name="b.dump"), bin_width=0.5)
    ok = prof.nu > 0.05
    np.testing.assert_allclose(prof2.T[ok], (c @ c) / 3, rtol=1e-9)
    np.testing.assert_allclose(prof2.T[ok], prof.T[ok], rtol=1e-9)


# ---------------------------------------------------------------------- contacts
def test_contact_stress_of_one_pair_by_hand(tmp_path):
    # sphere 1 at y = 1.9, sphere 2 at y = 1.0, x apart by 0.3 across the periodic boundary
    pos = [[3.85, 1.9, 1.0], [0.15, 1.0, 1.0]]
    f = np.array([0.4, 2.0, -0.1])                         # on 1 from 2
    frames = [{"step": 0, "pos": pos, "vel": [[0, 0, 0], [0, 0, 0]]}]
    dump = _write(tmp_path, frames)
    cpath = tmp_path / "c.dump"
    write_contacts(cpath, [{"step": 0, "rows": [[1, 2, *f]]}], lo=BOX_LO, hi=BOX_HI)
    prof = extract(dump, contacts=cpath, bin_width=0.25)
    r = np.array([-0.3, 0.9, 0.0])                         # minimum image of x1 - x2
    vslab = 8 * 0.25
    total = prof.sigma_contact.sum(axis=0) * vslab
    np.testing.assert_allclose(total, np.outer(r, f), atol=1e-14)      # sum r_a f_b
    i = np.searchsorted(prof.edges, 1.0)
    fr = np.array([0.25, 0.25, 0.25, 0.15]) / 0.9
    np.testing.assert_allclose(prof.sigma_contact[i: i + 4, 1, 1], fr * 0.9 * 2.0 / vslab, rtol=1e-13)
    np.testing.assert_allclose(prof.sigma_contact[i: i + 4, 1, 0], fr * 0.9 * 0.4 / vslab, rtol=1e-13)
    assert prof.sigma_yy[i] == pytest.approx(0.25 * 2.0 / vslab)
    assert prof.sigma_xy[i] == pytest.approx(0.25 * 0.4 / vslab)      # sigma[y, x]
    assert np.all(prof.sigma_contact[: i] == 0)


def test_contact_frames_must_match_steps(tmp_path):
    _, dump = _two_still_spheres(tmp_path)
    cpath = tmp_path / "c.dump"
    write_contacts(cpath, [{"step": 0, "rows": [[1, 2, 0, 1, 0]]}, {"step": 20, "rows": [[1, 2, 0, 1, 0]]}],
                   lo=BOX_LO, hi=BOX_HI)
    from theory.kit.errors import DumpError

    with pytest.raises(DumpError, match="no contact frame at step 10"):
        extract(dump, contacts=cpath)


# ---------------------------------------------------------------------- split and merge
def test_two_halves_merge_to_the_whole(tmp_path):
    rng = np.random.default_rng(7)
    frames = _noisy_shear_frames(rng, 8, 20, (0.5, 5.5), gamma=0.5, sigma=0.1, step=100)
    whole = _write(tmp_path, frames, name="whole.dump")
    a = _write(tmp_path, frames[:4], name="a.dump")
    b = _write(tmp_path, frames[4:], name="b.dump")
    kw = dict(bin_width=0.5, block_frames=2, mean_window=4)      # the halves split at a window boundary
    pw = extract(whole, **kw)
    pm = extract(a, **kw) + extract(b, **kw)
    for k in pw.sums:
        np.testing.assert_allclose(pm.sums[k], pw.sums[k], rtol=1e-13, atol=1e-15)
    for name in ("nu", "u", "T", "sigma_yy"):
        np.testing.assert_allclose(getattr(pm, name), getattr(pw, name), rtol=1e-12, equal_nan=True)
        np.testing.assert_allclose(pm.se(name), pw.se(name), rtol=1e-12, equal_nan=True)
    # and two files given together are read as one trajectory
    pt = extract([a, b], **kw)
    np.testing.assert_allclose(pt.T, pw.T, rtol=1e-13, equal_nan=True)
    with pytest.raises(ParameterError, match="cannot merge"):
        pw + extract(whole, bin_width=0.25)


def test_block_standard_error_of_independent_frames(tmp_path):
    # 64 frames, one sphere per frame with u drawn independently: the SE of the mean is
    # sd/sqrt(64) whatever the blocking level
    rng = np.random.default_rng(11)
    vx = rng.normal(1.0, 0.5, 64)
    frames = [{"step": k, "pos": [[1, 3.0, 1]], "vel": [[v, 0, 0]]} for k, v in enumerate(vx)]
    prof = extract(_write(tmp_path, frames), bin_width=0.5, block_frames=1)
    i = np.searchsorted(prof.edges, 3.0)
    assert prof.u[i] == pytest.approx(vx.mean(), rel=1e-12)
    ref = vx.std(ddof=1) / 8
    assert prof.se("u")[i] == pytest.approx(ref, rel=0.5)
    assert prof.se("u")[i] >= ref * (1 - 1e-12)       # level 0 is one of the candidates


def test_branch_vectors_from_the_dump_match_positions(tmp_path):
    # dem's contact columns: id1 id2 fn_x fn_y fn_z ft_x ft_y ft_z bx by bz
    pos = [[3.85, 1.9, 1.0], [0.15, 1.0, 1.0], [2.0, 3.0, 1.0]]
    frames = [{"step": 7, "pos": pos, "vel": [[0, 0, 0]] * 3}]
    dump = _write(tmp_path, frames)
    plain, named = tmp_path / "plain.dump", tmp_path / "named.dump"
    fn, ft = np.array([0.3, 1.5, 0.0]), np.array([0.1, 0.5, -0.1])
    write_contacts(plain, [{"step": 7, "rows": [[1, 2, *(fn + ft)], [3, 1, 0.2, 0.4, 0.0]]}], lo=BOX_LO, hi=BOX_HI)
    write_contacts(named, [{"step": 7, "rows": [[1, 2, *fn, *ft, -0.3, 0.9, 0.0],
                                                [3, 1, 0.2, 0.4, 0.0, 0, 0, 0, -1.85, 1.1, 0.0]]}],
                   lo=BOX_LO, hi=BOX_HI, names=("id1", "id2", "fn_x", "fn_y", "fn_z", "ft_x", "ft_y", "ft_z",
                                                "bx", "by", "bz"))
    a = extract(dump, contacts=plain, bin_width=0.25)
    b = extract(dump, contacts=named, bin_width=0.25)
    np.testing.assert_allclose(b.sigma_contact, a.sigma_contact, rtol=1e-13, atol=1e-15)
    assert np.abs(a.sigma_contact).sum() > 0


def test_temperature_of_a_maxwellian_shear_with_one_frame_blocks(tmp_path):
    # v = (gamma y, 0, 0) + N(0, sigma^2) per component: T = sigma^2.  Blocks of one frame; the
    # reference profile pools the window, so T is not biased by a mean estimated from few samples
    rng = np.random.default_rng(2)
    sigma, gamma, n, nf = 0.1, 0.4, 60, 120
    frames = _noisy_shear_frames(rng, nf, n, (1, 5), gamma=gamma, sigma=sigma)
    path = _write(tmp_path, frames)
    prof = extract(path, bin_width=0.5, block_frames=1)
    core = (prof.y > 1.5) & (prof.y < 4.5)
    samples = n * nf
    T = np.average(prof.T[core], weights=prof.nu[core])
    assert T == pytest.approx(sigma**2, rel=4 / math.sqrt(samples))          # ~ 5 % here
    assert prof.n_blocks == nf
    # a window of one frame: the mean from ~7 samples per bin per frame biases T low, visibly
    lone = extract(path, bin_width=0.5, block_frames=1, mean_window=1)
    T1 = np.average(lone.T[core], weights=lone.nu[core])
    assert T1 < T * 0.93


def test_bad_contact_file_and_changing_box_are_named(tmp_path):
    from theory.kit.errors import DumpError

    frames, dump = _two_still_spheres(tmp_path)
    bad = tmp_path / "notlocal.dump"
    bad.write_text(dump.read_text())                      # a per-atom dump given as contacts
    with pytest.raises(DumpError, match="notlocal.dump, frame 0: is not a LAMMPS dump local"):
        Extraction(dump, contacts=bad)                    # refused before any frame is read
    frames[1]["hi"] = (5.0, 6.0, 2.0)                     # the box grows in x at frame 1
    moving = tmp_path / "moving.dump"
    write_dump(moving, frames, lo=BOX_LO, hi=BOX_HI)
    with pytest.raises(DumpError, match=r"moving.dump, frame 1 \(step 10\): area"):
        extract(moving)
