"""An optional compiled path (numba) for the paper's model: the residual and Jacobian of the
collocation system of :mod:`theory.collocation`, its residual check and coefficient-tail gauge
(here), and the Newton iterations and the continuation along U that use them
(:mod:`theory.compiled_newton`), in loops over the nodes with a small dense LU per point.

It applies where :mod:`theory.fastpath` does (the paper's g0 and f0, a constant f2 ratio, every
node above nu = 0.4) and the walls are erodible, bumpy (Eqs. 11-12) or adiabatic, without
imposed wall values or a wall law; elsewhere, or without numba (``pip install -e '.[fast]'``),
or with ``SHEARBAND_COMPILED=0`` in the environment, the numpy path runs.  The coefficients
are the formulas of :mod:`theory.fastpath` themselves, compiled here, and the wall terms those
of :class:`theory.model.Model`, so both paths agree to roundoff.  numba is imported at the
first solve, not with the package; ``cache=True`` keeps the machine code on disk (in
``__pycache__/numba-<hash of the kernel and formula files>`` beside this file, or under
``NUMBA_CACHE_DIR``), so the compilation is paid once per machine and version of the kernels.

The kernels are plain Python functions marked by :func:`_kernel` (the formulas of
theory.fastpath by :func:`_formula`); :func:`kernels` compiles them, replacing each in the
namespaces of both kernel modules by its compiled version so that the kernels call compiled
helpers.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import types
from pathlib import Path

import numpy as np

from theory import fastpath

_PENDING: list = []      # (module namespace, name, reassociate, inline) of the kernels not compiled yet
_MODULES: dict = {}      # the namespaces of the kernel modules, by id
_COMPILED: dict = {}     # id of a kernel's Python function -> its compiled version
_SOURCES = ("compiled.py", "compiled_newton.py", "fastpath.py")  # the files of the kernels, which key their cache
_FORMULAS: dict = dict(vars(fastpath))  # the names that the kernels' copies of the formulas read


def _kernel(f=None, *, reassociate=False, inline=False):
    """Mark f to be compiled by :func:`kernels`; with ``reassociate``, its sums may be
    reordered (and multiply-adds fused) so that the loops over the nodes vectorise: for the
    linear algebra, never for the closed forms of the coefficients (NaN and inf keep their
    meaning either way).  With ``inline``, f is compiled into each kernel that calls it, so
    that a small helper costs no call in a loop; it then takes that kernel's ``reassociate``,
    which is why the formulas of theory.fastpath are called only by kernels without it."""
    def mark(f):
        _PENDING.append((f.__globals__, f.__name__, reassociate, inline))
        _MODULES[id(f.__globals__)] = f.__globals__
        return f
    return mark if f is None else mark(f)


def _formula(f):
    """A formula of :mod:`theory.fastpath` as an inlined kernel: a copy of f that reads a copy
    of that module's names (``_FORMULAS``), where the formulas it calls are compiled too, while
    theory.fastpath keeps f itself for numpy's arrays."""
    copy = _FORMULAS[f.__name__] = types.FunctionType(f.__code__, _FORMULAS, f.__name__, f.__defaults__)
    return _kernel(copy, inline=True)


ENABLED = os.environ.get("SHEARBAND_COMPILED", "1") != "0"
_WALL = {"erodible": 0, "bumpy": 1, "adiabatic": 2}
_CLOSURE = {"bed_bottom": 0, "bed_top": 1, "holdup": 2}
_ROOT_HALF_PI = math.sqrt(math.pi / 2.0)
_SIX_PI = 6.0 / math.pi


class _Namespace:
    pass


_NS = _Namespace()


@functools.cache
def _numba():
    try:
        import numba
    except ImportError:
        return None
    return numba


def kernels():
    """The compiled kernels (a namespace), or None where numba is not installed."""
    numba = _numba()
    if numba is None:
        return None
    if _PENDING:
        _compile(numba)
    return _NS


def _cache_dir(user: str) -> str:
    """numba's cache folder for this version of the kernel files (numba itself keys each
    function's cache on its own file only, not on the helpers it calls from another)."""
    here = Path(__file__).parent
    h = hashlib.sha1(b"".join((here / name).read_bytes() for name in _SOURCES)).hexdigest()[:12]
    return str((Path(user) if user else here / "__pycache__") / f"numba-{h}")


def _compile(numba):
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = _cache_dir(saved)
    try:
        while _PENDING:
            g, name, reassociate, inline = _PENDING.pop(0)
            f = g[name]
            _COMPILED[id(f)] = numba.njit(cache=True, error_model="numpy",
                                          fastmath={"reassoc", "contract"} if reassociate else False,
                                          inline="always" if inline else "never")(f)
            setattr(_NS, name, _COMPILED[id(f)])
        for g in _MODULES.values():  # each module's kernels and the helpers it took from the other
            for key, v in list(g.items()):
                if id(v) in _COMPILED:
                    g[key] = _COMPILED[id(v)]
    finally:
        numba.config.CACHE_DIR = saved


def available() -> bool:
    """Whether the compiled path can run (numba installed and not switched off)."""
    return ENABLED and kernels() is not None


def setup(problem):
    """(constants, wall kinds, wall constants, closure) of a problem for the kernels, or None
    where the compiled path does not apply (other forms, imposed wall values, a wall law, or
    the compiled path switched off or not installed)."""
    m = problem.model
    fast = m._fast
    if fast is None or not ENABLED:
        return None
    walls = (problem.bottom, problem.top)
    if any(b.slip is not None or b.flux is not None or b.law is not None for b in walls):
        return None
    key = (walls, problem.closure, problem.H)
    cache = m.__dict__.setdefault("_compiled_setup", {})
    got = cache.get(key)
    if got is None:
        if kernels() is None:
            return None
        c = np.array([*fast.constants, m.a1, m.a2_table, m.M, m.epsilon, m._f2_constant, m._w_bed,
                      problem.H if problem.H is not None else 0.0, m._w_empty, m.nu_bed])
        kinds = np.array([_WALL[b.kind] for b in walls], dtype=np.int64)
        wc = np.zeros((2, 5))
        for k, b in enumerate(walls):
            if b.kind == "bumpy":
                wc[k] = m.bumpy_constants(b.psi)
        got = cache[key] = (c, kinds, wc, _CLOSURE[problem.closure])
    return got


# ---------------------------------------------------------------------- kernels
g0_terms = _formula(fastpath.g0_terms)
f0_terms = _formula(fastpath.f0_terms)
interior_terms = _formula(fastpath.interior_terms)
point_terms = _formula(fastpath.point_terms)
slip_coefficient = _formula(fastpath.slip_coefficient)


@_kernel
def _coefficients(c, w, out):
    """(nu, A, A', B, B', C, C') of :func:`theory.fastpath.interior_terms`, and x = nu_s - nu,
    at one value of the solver's variable w = ln x, into ``out`` (8); False where the paper's
    formulas do not hold (nu <= 0.4, or x not finite)."""
    x = math.exp(w)
    if not (x < c[1]) or not (x > 0.0):
        return False
    out[0], out[1], out[2], out[3], out[4], out[5], out[6] = interior_terms(c, x, True)
    out[7] = x
    return True


@_kernel
def _wall(c, kind, wc, nu, s, out):
    """The flux into the flow and the slip at a wall, each with d/dnu and d/ds, into ``out``
    (q, q_nu, q_s, u, u_nu, u_s): :meth:`theory.model.Model.erodible_flux` and
    :meth:`theory.model.Model.bumpy_flux` with the paper's g0 and f0."""
    for k in range(6):
        out[k] = 0.0
    if kind == 2:
        return
    g, g1, ph, ph1, f0, f01 = point_terms(c, nu)
    a1, a2, M, eps, r = c[11], c[12], c[13], c[14], c[15]
    L = f0 * s * a1 / (a2 * r)
    if kind == 0:
        qe = -2.0 * math.sqrt(3.0 * M * (1.0 - eps) / (math.pi * L * a1 * ph))
        out[0], out[1], out[2] = qe, qe * (-0.5 * ph1 / ph - 0.5 * f01 / f0), -0.5 * qe / s
        return
    coef, coef1 = slip_coefficient(nu, g, g1, wc[0], wc[1], wc[2], wc[4])
    ra = math.sqrt(a1 * ph)
    base = _ROOT_HALF_PI * s / ra
    uB = coef * base
    duB = base * (coef1 - 0.5 * coef * ph1 / ph)
    duBs = uB / s
    diss = wc[3] * (1.0 - eps) / (ra * L)
    out[0], out[1], out[2] = s * uB - diss, s * duB - diss * (-0.5 * ph1 / ph - f01 / f0), uB + s * duBs + diss / s
    out[3], out[4], out[5] = uB, duB, duBs


@_kernel(reassociate=True, inline=True)
def _row_products(A, i, u, ku, v, kv):
    """Row i of A times u[ku:ku + m] and times v[kv:kv + m] (m = A.shape[1]), in one pass over
    the row."""
    a = 0.0
    b = 0.0
    for j in range(A.shape[1]):
        a += A[i, j] * u[ku + j]
        b += A[i, j] * v[kv + j]
    return a, b


@_kernel(inline=True)
def _mean(v):
    """The mean of the entries of v, summed in order."""
    t = 0.0
    for a in v:
        t += a
    return t / v.shape[0]


@_kernel(inline=True)
def _walls(z, U, N, c, kinds, wc, nu, integral):
    """The walls at both ends of a state z (with nu at its nodes): the bottom's and the top's
    (q, q_nu, q_s, u, u_nu, u_s) of :func:`_wall`, and the residuals of the flux conditions at
    the bottom and the top and of the velocity condition (rows 2N to 2N + 2 of
    :func:`_residual`), with ``integral`` the quadrature of B over the nodes."""
    n1 = N + 1
    s, d = z[2 * n1], z[2 * n1 + 1]
    wall_b = np.empty(6)
    wall_t = np.empty(6)
    _wall(c, kinds[0], wc[0], nu[0], s, wall_b)
    _wall(c, kinds[1], wc[1], nu[N], s, wall_t)
    return wall_b, wall_t, z[n1] - wall_b[0], z[2 * n1 - 1] + wall_t[0], d * s * integral + wall_b[3] + wall_t[3] - U


@_kernel(reassociate=True, inline=True)
def _nodes(z, N, W, c, work):
    """The terms of :func:`_residual` at the nodes of a state z into the rows of ``work`` (9,
    N + 1): x, nu, A/x, the fluxes F0, F1 and the derivatives dw, dq, ds, wb; returns (ok, the
    quadratures of B and of nu over the nodes), ok False where the paper's formulas do not hold
    at a node."""
    n1 = N + 1
    s, d = z[2 * n1], z[2 * n1 + 1]
    x, nu, Ax, F0, F1 = work[0], work[1], work[2], work[3], work[4]
    dw, dq, ds, wb = work[5], work[6], work[7], work[8]
    co = np.empty(8)
    integral = 0.0
    holdup = 0.0
    for j in range(n1):
        if not _coefficients(c, z[j], co):
            return False, 0.0, 0.0
        A, A1, B, B1, C, C1, xj = co[1], co[2], co[3], co[4], co[5], co[6], co[7]
        x[j], nu[j] = xj, co[0]
        Ax[j] = A / xj
        Qj = z[n1 + j]
        F0[j] = Qj * Ax[j]                                 # -dw/dxi / delta
        F1[j] = (s * s) * B - C * (1.0 / s)                # dQ/dxi / delta
        dw[j] = d * (Qj * (A1 + Ax[j]))                    # -d/dw of delta Q A/x
        dq[j] = d * ((s * s) * B1 - C1 * (1.0 / s)) * xj   # -d/dw of delta (s^2 B - C/s)
        ds[j] = (-2.0 * d * s) * B - (d / (s * s)) * C     # -d/ds of the same
        wb[j] = W[j] * B1 * xj
        integral += W[j] * B
        holdup += W[j] * co[0]
    return True, integral, holdup


@_kernel(reassociate=True)
def _residual(z, U, N, P, PD, W, c, kinds, wc, closure, jac, R, J, work):
    """The residual of :func:`theory.collocation.residual` at one state z into R and, with
    ``jac``, its Jacobian into J (every entry written); ``work`` is (9, N + 1) scratch.
    False where the paper's formulas do not hold at a node."""
    n1 = N + 1
    n = 2 * n1 + 2
    i_s, i_d = 2 * n1, 2 * n1 + 1
    s, d = z[i_s], z[i_d]
    ok, integral, holdup = _nodes(z, N, W, c, work)
    if not ok:
        return False
    x, nu, Ax, F0, F1 = work[0], work[1], work[2], work[3], work[4]
    dw, dq, ds, wb = work[5], work[6], work[7], work[8]
    for i in range(N):  # the five products of row i in one pass over the rows of PD and P
        a = 0.0
        b = 0.0
        p0 = 0.0
        p1 = 0.0
        p2 = 0.0
        for j in range(n1):
            a += PD[i, j] * z[j]
            b += PD[i, j] * z[n1 + j]
            p0 += P[i, j] * F0[j]
            p1 += P[i, j] * F1[j]
            p2 += P[i, j] * ds[j]
        R[i] = a + d * p0
        R[N + i] = b - d * p1
        if jac:
            for j in range(n1):
                J[i, j] = PD[i, j] - P[i, j] * dw[j]
                J[i, n1 + j] = P[i, j] * (d * Ax[j])
                J[N + i, j] = P[i, j] * dq[j]
                J[N + i, n1 + j] = PD[i, j]
            J[i, i_s] = 0.0
            J[i, i_d] = p0
            J[N + i, i_s] = p2
            J[N + i, i_d] = -p1
    iB, iT, iU, iC = 2 * N, 2 * N + 1, 2 * N + 2, 2 * N + 3
    wall_b, wall_t, R[iB], R[iT], R[iU] = _walls(z, U, N, c, kinds, wc, nu, integral)
    if closure == 0:
        R[iC] = z[0] - c[16]
    elif closure == 1:
        R[iC] = z[N] - c[16]
    else:
        R[iC] = _SIX_PI * d * holdup - c[17]
    if not jac:
        return True
    for r in range(iB, n):
        for j in range(n):
            J[r, j] = 0.0
    J[iB, n1] = 1.0
    J[iB, 0] = wall_b[1] * x[0]
    J[iB, i_s] = -wall_b[2]
    J[iT, 2 * n1 - 1] = 1.0
    J[iT, N] = -wall_t[1] * x[N]
    J[iT, i_s] = wall_t[2]
    for j in range(n1):
        J[iU, j] = (-d * s) * wb[j]
    J[iU, 0] -= wall_b[4] * x[0]
    J[iU, N] -= wall_t[4] * x[N]
    J[iU, i_s] = d * integral + wall_b[5] + wall_t[5]
    J[iU, i_d] = s * integral
    if closure == 0:
        J[iC, 0] = 1.0
    elif closure == 1:
        J[iC, N] = 1.0
    else:
        for j in range(n1):
            J[iC, j] = (-_SIX_PI * d) * (W[j] * x[j])
        J[iC, i_d] = _SIX_PI * holdup
    return True


@_kernel
def stack_residual(Z, U, N, P, PD, W, c, kinds, wc, closure, jac):
    """(R, J, ok) of a stack of states Z (B, n) at velocities U (B,); J is (B, n, n) (empty
    without ``jac``); ok is False where the paper's formulas do not hold at some node."""
    B, n = Z.shape
    R = np.empty((B, n))
    J = np.empty((B, n, n) if jac else (B, 0, 0))
    Jb = np.empty((n, n))
    work = np.empty((9, N + 1))
    for b in range(B):
        if not _residual(Z[b], U[b], N, P, PD, W, c, kinds, wc, closure, jac, R[b], Jb, work):
            return R, J, False
        if jac:
            J[b] = Jb
    return R, J, True


@_kernel
def _flux_scale(z, N, U, flux_floor):
    """:func:`theory.collocation._flux_scales` of one state."""
    qs = 0.0
    for j in range(N + 1, 2 * N + 2):
        qs = max(qs, abs(z[j]))
    return max(max(qs, flux_floor * abs(z[2 * N + 2]) * U), 1e-300)


@_kernel(reassociate=True)
def _check_one(z, U, N, E2, W, c, kinds, wc, closure, flux_floor, out):
    """The residual check of one state into ``out`` (r, u_bottom, u_top); False where the
    paper's formulas do not hold at a node or a check point."""
    n1 = N + 1
    Mt = E2.shape[0] // 2
    out[0], out[1], out[2] = np.inf, np.nan, np.nan
    nus = c[0]
    s, d = z[2 * n1], z[2 * n1 + 1]
    bad = False
    for j in range(n1):
        if not (nus - math.exp(z[j]) > 0.0):
            bad = True
    rows = np.empty((4, Mt))  # w, w', Q and Q' at the check points
    for i in range(Mt):
        rows[0, i], rows[2, i] = _row_products(E2, i, z, 0, z, n1)
        rows[1, i], rows[3, i] = _row_products(E2, Mt + i, z, 0, z, n1)
        if not (nus - math.exp(rows[0, i]) > 0.0):
            bad = True
    if bad:
        return True
    co = np.empty(8)
    qs = _flux_scale(z, N, U, flux_floor)
    e1 = 0.0
    axmax = 0.0
    e2 = 0.0
    pdmax = 0.0
    finite = True
    for i in range(Mt):
        if not _coefficients(c, rows[0, i], co):
            return False
        Ax = co[1] / co[7]
        prod = (d * s * s) * co[3]
        diss = (d / s) * co[5]
        v1 = abs(rows[1, i] + d * rows[2, i] * Ax)
        v2 = abs(rows[3, i] - (prod - diss))
        if not (math.isfinite(v1) and math.isfinite(v2) and math.isfinite(Ax) and math.isfinite(prod + diss)):
            finite = False
        e1 = max(e1, v1)
        axmax = max(axmax, Ax)
        e2 = max(e2, v2)
        pdmax = max(pdmax, prod + diss)
    work = np.empty((9, n1))
    ok, integral, holdup = _nodes(z, N, W, c, work)
    if not ok:
        return False
    nu = work[1]
    wall_b, wall_t, r_b, r_t, r_u = _walls(z, U, N, c, kinds, wc, nu, integral)
    terms = np.empty(6)
    terms[0] = e1 / max(d * axmax * qs, 1e-300)
    terms[1] = e2 / pdmax
    terms[2] = abs(r_b) / qs
    terms[3] = abs(r_t) / qs
    terms[4] = abs(r_u) / max(U, 1e-300)
    if closure == 2:
        terms[5] = abs(_SIX_PI * d * holdup - c[17]) / c[17]
    else:
        terms[5] = abs(nu[0 if closure == 0 else N] - c[19]) / c[19]
    worst = 0.0
    for k in range(6):
        if not math.isfinite(terms[k]):
            finite = False
        worst = max(worst, terms[k])
    out[0], out[1], out[2] = (worst if finite else np.inf), wall_b[3], wall_t[3]
    return True


@_kernel
def check_batch(Z, U, N, E2, W, c, kinds, wc, closure, flux_floor):
    """(r, u_bottom, u_top, ok) of :func:`theory.collocation._check_batch`; ok is False where the
    paper's formulas do not hold at a node or a check point (the caller then takes the numpy
    path)."""
    B = Z.shape[0]
    out = np.empty((3, B))
    for b in range(B):
        if not _check_one(Z[b], U[b], N, E2, W, c, kinds, wc, closure, flux_floor, out[:, b]):
            return out[0], out[1], out[2], False
    return out[0], out[1], out[2], True


@_kernel(reassociate=True)
def _resolution_one(z, N, U, T, nu_s, flux_floor, nu):
    """:func:`theory.collocation._resolution` of one state (``nu`` is N + 1 scratch)."""
    n1 = N + 1
    for j in range(n1):
        nu[j] = nu_s - math.exp(z[j])
    mean = _mean(nu)
    tn = 0.0
    tq = 0.0
    for k in range(T.shape[0]):
        a, q = _row_products(T, k, nu, 0, z, n1)
        if a != a or q != q:
            return np.nan
        tn = max(tn, abs(a))
        tq = max(tq, abs(q))
    return max(tn / mean, tq / _flux_scale(z, N, U, flux_floor))


@_kernel
def resolution_batch(Z, U, N, T, nu_s, flux_floor):
    """:func:`theory.collocation._resolution_batch` of a stack of states."""
    B = Z.shape[0]
    out = np.empty(B)
    nu = np.empty(N + 1)
    for b in range(B):
        out[b] = _resolution_one(Z[b], N, U[b], T, nu_s, flux_floor, nu)
    return out


@_kernel
def nodes_needed(cn, cq, nu, z, N, U, tol, flux_floor, refine_factor):
    """:func:`theory.collocation._nodes_needed` from the Chebyshev coefficients of nu and Q
    (``cn``, ``cq``), nu and the state z at velocity U."""
    mean = _mean(nu)
    qs = _flux_scale(z, N, U, flux_floor)
    lt = math.log(tol)
    need = N
    k0 = N // 2
    m = N + 1 - k0
    logc = np.empty(m)
    for which in range(2):
        scale = mean if which == 0 else qs
        top = -np.inf
        for i in range(m):
            a = cn[k0 + i] if which == 0 else cq[k0 + i]
            logc[i] = math.log(max(abs(a) / scale, 1e-300))
            top = max(top, logc[i])
        if top <= lt:
            continue
        km = k0 + 0.5 * (m - 1)
        lm = _mean(logc)
        num = 0.0
        den = 0.0
        for i in range(m):
            kc = k0 + i - km
            num += kc * logc[i]
            den += kc * kc
        slope = num / den
        intercept = lm - slope * km
        if slope < -0.05:  # geometric decay: extrapolate the fitted line down to tol
            need = max(need, int(math.ceil((intercept - lt) / -slope)) + 2)
        else:
            need = max(need, int(math.ceil(N * refine_factor)))
    return need
