"""Compiled per-solution kernels (numba): joints 3-6, 2*pi-equivalents, the FK check, the
closed form's generic pass and the check of the requested poses.

These are the inner loops that every solver runs once per candidate solution. As numpy passes
they cost one pass over memory per arithmetic step (several hundred passes for joints 3-6 and the
FK check); compiled, each solution is computed in registers. The arithmetic is that of
Rodrigues' formula, the Paden-Kahan subproblems of :mod:`hiika.subproblems` and the modified DH
chain of :mod:`hiika.kinematics`, in IEEE double precision: no fast-math reassociation, so the
results agree with those numpy forms to rounding.

Compiled on first use and cached on disk (numba's ``cache=True``, see :func:`compiled`); a cold
compile of every kernel takes 10-20 s on 2 cores, :func:`hiika.warm_up` does it ahead of use.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

TWO_PI = 2.0 * math.pi


def compiled(*, inline: bool = False) -> Callable[[Callable[..., Any]], Any]:
    """numba's njit for this package: IEEE arithmetic (no fast-math), no GIL, cached on disk.

    ``inline`` marks a helper that LLVM inlines into its callers (measured: a third less time
    per pose than calls). Where no cache location is writable (a read-only install with no
    NUMBA_CACHE_DIR), numba refuses ``cache=True``; the function is then compiled in every
    process instead of failing at import.
    """

    def deco(fn: Callable[..., Any]) -> Any:
        opts: dict[str, Any] = {"nogil": True, "error_model": "numpy", "forceinline": inline}
        try:
            return numba.njit(cache=True, **opts)(fn)
        except RuntimeError:
            return numba.njit(cache=False, **opts)(fn)

    return deco


_kernel = compiled()
_helper = compiled(inline=True)

# Singularity bits, as in hiika.result (numba compiles these as constants).
_SHOULDER, _ELBOW, _WRIST = 1, 2, 4


# atan(x) for x >= 0 as in Cephes (atan.c): reduction to |x| <= 0.66, then a rational
# approximation; with the division in atan2, within 2 ulp of math.atan2 (checked by the tests on
# millions of random arguments) and half its time, the most frequent function of these kernels.
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
_AP = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
       -1.228866684490136173410e2, -6.485021904942025371773e1)
_AQ = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
       4.853903996359136964868e2, 1.945506571482613964425e2)


@_helper
def _atan_pos(x):
    """atan(x) for x >= 0 (x = inf gives pi / 2)."""
    if x > _T3P8:
        y, x, extra = 0.5 * math.pi, -1.0 / x, _MOREBITS
    elif x <= 0.66:
        y, extra = 0.0, 0.0
    else:
        y, x, extra = 0.25 * math.pi, (x - 1.0) / (x + 1.0), 0.5 * _MOREBITS
    z = x * x
    num = (((_AP[0] * z + _AP[1]) * z + _AP[2]) * z + _AP[3]) * z + _AP[4]
    den = ((((z + _AQ[0]) * z + _AQ[1]) * z + _AQ[2]) * z + _AQ[3]) * z + _AQ[4]
    return y + ((x * (z * num / den) + x) + extra)


@_helper
def atan2(y, x):
    """math.atan2 for finite arguments to within 2 ulp, signed zeros included [rad]."""
    ax, ay = abs(x), abs(y)
    if ax == 0.0 and ay == 0.0:
        t = 0.0
    else:
        t = _atan_pos(ay / ax) if ax > 0.0 else 0.5 * math.pi
    if math.copysign(1.0, x) < 0.0:
        t = math.pi - t
    return math.copysign(t, y)


# cos x and sin x as in fdlibm (k_sin.c, k_cos.c): x reduced by pi/2 in two parts (exact for the
# joint angles here, |x| < 1e5), then the minimax polynomials on [-pi/4, pi/4]. Within 1 ulp of
# the libm functions (checked by the tests), without the two calls per joint of the FK check.
_PIO2_1 = 1.57079632673412561417e+00  # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # pi/2 - _PIO2_1
_S = (-1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04,
      2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10)
_C = (4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05,
      -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11)


@_helper
def _cos_sin(x):
    """(cos x, sin x) for |x| < 1e5 [rad], each within 1.2e-16."""
    k = np.rint(x * (2.0 / math.pi))
    r = (x - k * _PIO2_1) - k * _PIO2_1T
    z = r * r
    sn = r + (z * r) * (_S[0] + z * (_S[1] + z * (_S[2] + z * (_S[3] + z * (_S[4] + z * _S[5])))))
    rc = z * (_C[0] + z * (_C[1] + z * (_C[2] + z * (_C[3] + z * (_C[4] + z * _C[5])))))
    # 1 - z/2 as (1 - qx) - (z/2 - qx), qx = z/2 cut to 21 fraction bits: both parts exact.
    qx = math.floor(0.5 * z * 2097152.0) * (1.0 / 2097152.0)
    cs = (1.0 - qx) - ((0.5 * z - qx) - z * rc)
    # The quadrant without branches (it is random from one joint to the next).
    m = int(k) & 3
    odd = (m & 1) == 1
    c_base = sn if odd else cs
    s_base = cs if odd else sn
    return (c_base * (1.0 - 2.0 * (((m + 1) >> 1) & 1)),
            s_base * (1.0 - 2.0 * ((m >> 1) & 1)))


@_helper
def _rot(H, ax, i, c, s, v0, v1, v2):
    """v rotated about the unit axis H[i] by the angle with cosine c and sine s (Rodrigues).

    ``ax[i]`` is m (0-2) for an axis +e_m, m + 3 for -e_m, -1 for any other: a rotation about
    a coordinate axis leaves that component of v exactly as it is.
    """
    m = ax[i]
    if m >= 3:
        m -= 3
        s = -s
    if m == 0:
        return v0, c * v1 - s * v2, s * v1 + c * v2
    if m == 1:
        return c * v0 + s * v2, v1, c * v2 - s * v0
    if m == 2:
        return c * v0 - s * v1, s * v0 + c * v1, v2
    h = H[i]
    hv = h[0] * v0 + h[1] * v1 + h[2] * v2
    w = (1.0 - c) * hv
    x0 = (h[1] * v2 - h[2] * v1) * s + c * v0 + w * h[0]
    x1 = (h[2] * v0 - h[0] * v2) * s + c * v1 + w * h[1]
    x2 = (h[0] * v1 - h[1] * v0) * s + c * v2 + w * h[2]
    return x0, x1, x2


@_helper
def _sp1_args(H, ax, i, p0, p1, p2, q0, q1, q2):
    """((p' x q') . h, p' . q') for the parts p', q' of p and q normal to the unit axis H[i]."""
    m = ax[i]
    if m >= 0:
        sign = 1.0
        if m >= 3:
            m -= 3
            sign = -1.0
        if m == 0:
            return sign * (p1 * q2 - p2 * q1), p1 * q1 + p2 * q2
        if m == 1:
            return sign * (p2 * q0 - p0 * q2), p2 * q2 + p0 * q0
        return sign * (p0 * q1 - p1 * q0), p0 * q0 + p1 * q1
    h = H[i]
    ph = p0 * h[0] + p1 * h[1] + p2 * h[2]
    qh = q0 * h[0] + q1 * h[1] + q2 * h[2]
    a0, a1, a2 = p0 - ph * h[0], p1 - ph * h[1], p2 - ph * h[2]
    b0, b1, b2 = q0 - qh * h[0], q1 - qh * h[1], q2 - qh * h[2]
    y = (a1 * b2 - a2 * b1) * h[0] + (a2 * b0 - a0 * b2) * h[1] + (a0 * b1 - a1 * b0) * h[2]
    x = a0 * b0 + a1 * b1 + a2 * b2
    return y, x


@_helper
def _unit_cs(y, x):
    """Cosine and sine of atan2(y, x) from its arguments; (1, 0) where both are zero."""
    nrm = math.sqrt(x * x + y * y)
    if nrm == 0.0:
        return 1.0, 0.0
    inv = 1.0 / nrm
    return x * inv, y * inv


@_helper
def _sp2(H, ax, ia, ib, p, r0, r1, r2, out_q, out_cs, row):
    """Both solutions of R(ha, qa) R(hb, qb) p = r into out_q[row, col, 0:2] = (qa, qb).

    The axes are ha = H[ia], hb = H[ib] (codes ``ax`` as in :func:`_rot`).

    ``out_cs[row, col]`` gets (cos qa, sin qa, cos qb, sin qb). Returns gamma^2 (negative when
    there is no solution), computed as in :func:`hiika.subproblems.sp2`.
    """
    ha, hb = H[ia], H[ib]
    n0 = ha[1] * hb[2] - ha[2] * hb[1]
    n1 = ha[2] * hb[0] - ha[0] * hb[2]
    n2 = ha[0] * hb[1] - ha[1] * hb[0]
    cth = ha[0] * hb[0] + ha[1] * hb[1] + ha[2] * hb[2]
    den = 1.0 - cth * cth
    ra = r0 * ha[0] + r1 * ha[1] + r2 * ha[2]
    pb = p[0] * hb[0] + p[1] * hb[1] + p[2] * hb[2]
    alpha = (ra - cth * pb) / den
    beta = (pb - cth * ra) / den
    nn = n0 * n0 + n1 * n1 + n2 * n2
    # The squared out-of-plane part from the components normal to each axis (preserved by the
    # rotations), subtracting the smaller term: accurate where gamma is small.
    if beta * beta <= alpha * alpha:
        x0 = r1 * ha[2] - r2 * ha[1]
        x1 = r2 * ha[0] - r0 * ha[2]
        x2 = r0 * ha[1] - r1 * ha[0]
        gamma2 = (x0 * x0 + x1 * x1 + x2 * x2) / nn - beta * beta
    else:
        x0 = p[1] * hb[2] - p[2] * hb[1]
        x1 = p[2] * hb[0] - p[0] * hb[2]
        x2 = p[0] * hb[1] - p[1] * hb[0]
        gamma2 = (x0 * x0 + x1 * x1 + x2 * x2) / nn - alpha * alpha
    gamma = math.sqrt(gamma2) if gamma2 > 0.0 else 0.0
    for col in range(2):
        sg = gamma if col == 0 else -gamma
        c0 = alpha * ha[0] + beta * hb[0] + sg * n0
        c1 = alpha * ha[1] + beta * hb[1] + sg * n1
        c2 = alpha * ha[2] + beta * hb[2] + sg * n2
        y, x = _sp1_args(H, ax, ib, p[0], p[1], p[2], c0, c1, c2)
        out_q[row, col, 1] = atan2(y, x)
        out_cs[row, col, 2], out_cs[row, col, 3] = _unit_cs(y, x)
        y, x = _sp1_args(H, ax, ia, c0, c1, c2, r0, r1, r2)
        out_q[row, col, 0] = atan2(y, x)
        out_cs[row, col, 0], out_cs[row, col, 1] = _unit_cs(y, x)
    return gamma2


@_helper
def _complete_one(h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, singular_tol, w, R06, line_dir,
                  q1, q2, c1, s1, c2, s2, seed3, use_seed, out, q34, cs34):
    """Joints 3-6 of one (q1, q2) candidate, both elbow-axis branches, into ``out`` (2, 6).

    ``w`` (3,) is W - O, ``R06`` (3, 3) frame 6's rotation, ``line_dir`` (3,) the elbow line;
    ``q34`` (1, 2, 2) and ``cs34`` (1, 2, 4) are scratch. Returns ``(ok, flags)``: whether the
    elbow-axis subproblem has a solution, and the singularity bits (the same for both branches).
    """
    # W moved back through joints 1-2, relative to E0: joints 3-4 carry W0 - E0 onto it.
    a0, a1, a2 = _rot(hs, ax, 0, c1, -s1, w[0], w[1], w[2])
    r0, r1, r2 = _rot(hs, ax, 1, c2, -s2, a0, a1, a2)
    r0, r1, r2 = r0 + (O[0] - E0[0]), r1 + (O[1] - E0[1]), r2 + (O[2] - E0[2])
    gam2 = _sp2(hs, ax, 2, 3, p45, r0, r1, r2, q34, cs34, 0)
    ok = gam2 >= -(1e-12 * d5) ** 2
    x0 = r1 * h[2, 2] - r2 * h[2, 1]
    x1 = r2 * h[2, 0] - r0 * h[2, 2]
    x2 = r0 * h[2, 1] - r1 * h[2, 0]
    r_perp = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if use_seed and r_perp <= 1e-13 * d5:
        # Arm stretched (W on axis 3): q3 is free, q5 takes up the rest; q3 from the seed.
        for col in range(2):
            q34[0, col, 0] = seed3
            cs34[0, col, 0], cs34[0, col, 1] = math.cos(seed3), math.sin(seed3)
    f = 0
    if r_perp <= singular_tol * d5:
        f |= _ELBOW
    b0, b1, b2 = _rot(hs, ax, 1, c2, s2, E0[0] - O[0], E0[1] - O[1], E0[2] - O[2])
    e0, e1, e2 = _rot(hs, ax, 0, c1, s1, b0, b1, b2)
    x0 = e1 * h[0, 2] - e2 * h[0, 1]
    x1 = e2 * h[0, 0] - e0 * h[0, 2]
    x2 = e0 * h[0, 1] - e1 * h[0, 0]
    if math.sqrt(x0 * x0 + x1 * x1 + x2 * x2) <= singular_tol * d3:
        f |= _SHOULDER
    if abs(e0 * line_dir[0] + e1 * line_dir[1] + e2 * line_dir[2]) <= singular_tol * d3:
        f |= _WRIST
    # Joints 5 and 6 take (R1 R2 R3 R4)^T R06 R0z^T; only its action on axis 6 (joint 5 turns
    # it into place) and on a vector normal to it (joint 6) is needed: R06 ua and R06 ub.
    u0 = R06[0, 0] * ua[0] + R06[0, 1] * ua[1] + R06[0, 2] * ua[2]
    u1 = R06[1, 0] * ua[0] + R06[1, 1] * ua[1] + R06[1, 2] * ua[2]
    u2 = R06[2, 0] * ua[0] + R06[2, 1] * ua[1] + R06[2, 2] * ua[2]
    v0 = R06[0, 0] * ub[0] + R06[0, 1] * ub[1] + R06[0, 2] * ub[2]
    v1 = R06[1, 0] * ub[0] + R06[1, 1] * ub[1] + R06[1, 2] * ub[2]
    v2 = R06[2, 0] * ub[0] + R06[2, 1] * ub[1] + R06[2, 2] * ub[2]
    u0, u1, u2 = _rot(hs, ax, 0, c1, -s1, u0, u1, u2)
    u0, u1, u2 = _rot(hs, ax, 1, c2, -s2, u0, u1, u2)
    v0, v1, v2 = _rot(hs, ax, 0, c1, -s1, v0, v1, v2)
    v0, v1, v2 = _rot(hs, ax, 1, c2, -s2, v0, v1, v2)
    for col in range(2):
        c3, s3 = cs34[0, col, 0], cs34[0, col, 1]
        c4, s4 = cs34[0, col, 2], cs34[0, col, 3]
        m0, m1, m2 = _rot(hs, ax, 2, c3, -s3, u0, u1, u2)
        m0, m1, m2 = _rot(hs, ax, 3, c4, -s4, m0, m1, m2)
        n0, n1, n2 = _rot(hs, ax, 2, c3, -s3, v0, v1, v2)
        n0, n1, n2 = _rot(hs, ax, 3, c4, -s4, n0, n1, n2)
        y, x = _sp1_args(hs, ax, 4, hs[5, 0], hs[5, 1], hs[5, 2], m0, m1, m2)
        out[col, 4] = atan2(y, x)
        c5, s5 = _unit_cs(y, x)
        n0, n1, n2 = _rot(hs, ax, 4, c5, -s5, n0, n1, n2)
        y, x = _sp1_args(hs, ax, 5, vs[0], vs[1], vs[2], n0, n1, n2)
        out[col, 0] = q1
        out[col, 1] = q2
        out[col, 2] = q34[0, col, 0]
        out[col, 3] = q34[0, col, 1]
        out[col, 5] = atan2(y, x)
    return ok, f


@_kernel
def complete_batch(h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, singular_tol,
                   w, R06, line_dir, idx, q1, q2, cs12, seed, has_seed):
    """Joints 3-6 for each (q1, q2) candidate, both elbow-axis branches (see core.complete).

    Args:
        h: Joint axes at q = 0 in frame 0, (6, 3); ``hs`` the same with components at rounding
            level set to 0 (the orientation chain), (6, 3).
        O, E0, p45: Shoulder point, elbow point at q = 0, and W0 - E0, each (3,) [m].
        ua, ub: R0z^T z6 and R0z^T v (v normal to axis 6), (3,) each.
        vs: v with rounding-level components set to 0, (3,).
        d3, d5: Link lengths [m]; singular_tol: relative tolerance of the flags.
        w: W - O per pose, (n, 3) [m]; R06: frame 6 rotation per pose, (n, 3, 3);
            line_dir: elbow line direction per pose, (n, 3).
        idx: Pose of each candidate, (k,); q1, q2: (k,) [rad]; cs12: (k, 4) their
            (cos q1, sin q1, cos q2, sin q2).
        seed: (n, 6) seeds (any (1, 6) array when ``has_seed`` is False) [rad].

    Returns:
        ``(q, ok, flags)``: (k, 2, 6) [rad], (k,) bool, (k, 2) int64.
    """
    k = idx.shape[0]
    q = np.empty((k, 2, 6))
    ok = np.empty(k, dtype=np.bool_)
    flags = np.zeros((k, 2), dtype=np.int64)
    q34 = np.empty((1, 2, 2))
    cs34 = np.empty((1, 2, 4))
    for i in range(k):
        j = idx[i]
        ok[i], f = _complete_one(
            h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, singular_tol, w[j], R06[j], line_dir[j],
            q1[i], q2[i], cs12[i, 0], cs12[i, 1], cs12[i, 2], cs12[i, 3],
            seed[j, 2] if has_seed else 0.0, has_seed, q[i], q34, cs34)
        flags[i, 0] = f
        flags[i, 1] = f
    return q, ok, flags


@_helper
def _wrap(x):
    """x wrapped to [-pi, pi] (the nearest whole-turn equivalent of 0)."""
    return x - TWO_PI * np.rint(x * (1.0 / TWO_PI))


@_helper
def _fk_error(a, ca, sa, d, off, b, qrow, Tp, TR, S):
    """FK position [m] and orientation [rad] error of one joint vector against a target.

    Args:
        a, ca, sa, d, off: DH a, cos alpha, sin alpha, d, theta offset, each (6,).
        b: The tool point in frame 6, (3,) [m].
        qrow: Joint vector (6,) [rad].
        Tp: Target tool point in frame 0, (3,) [m].
        TR: Target tool rotation in frame 0 times the tool rotation's transpose, (3, 3).
        S: A (2, 6) scratch array.
    """
    # Columns (x, y, z) of the rotation and the origin, joint by joint:
    # modified DH, T_i = Rot_x(alpha) Trans_x(a) Rot_z(theta) Trans_z(d).
    x0, x1, x2 = 1.0, 0.0, 0.0
    y0, y1, y2 = 0.0, 1.0, 0.0
    z0, z1, z2 = 0.0, 0.0, 1.0
    p0, p1, p2 = 0.0, 0.0, 0.0
    # The cosines and sines first, then the chain.
    for i in range(6):
        S[0, i], S[1, i] = _cos_sin(qrow[i] + off[i])
    for i in range(6):
        ct, st = S[0, i], S[1, i]
        p0 += a[i] * x0
        p1 += a[i] * x1
        p2 += a[i] * x2
        c, s = ca[i], sa[i]
        y0, z0 = c * y0 + s * z0, c * z0 - s * y0
        y1, z1 = c * y1 + s * z1, c * z1 - s * y1
        y2, z2 = c * y2 + s * z2, c * z2 - s * y2
        x0, y0 = ct * x0 + st * y0, ct * y0 - st * x0
        x1, y1 = ct * x1 + st * y1, ct * y1 - st * x1
        x2, y2 = ct * x2 + st * y2, ct * y2 - st * x2
        p0 += d[i] * z0
        p1 += d[i] * z1
        p2 += d[i] * z2
    # The tool point p6 + R6 b against the target's, the rotation R6 against TR = R_0_tool B^T:
    # the distances of the tool pose to the target, as rigid motions preserve them.
    e0 = p0 + x0 * b[0] + y0 * b[1] + z0 * b[2] - Tp[0]
    e1 = p1 + x1 * b[0] + y1 * b[1] + z1 * b[2] - Tp[1]
    e2 = p2 + x2 * b[0] + y2 * b[1] + z2 * b[2] - Tp[2]
    f2 = ((x0 - TR[0, 0]) ** 2 + (x1 - TR[1, 0]) ** 2 + (x2 - TR[2, 0]) ** 2
          + (y0 - TR[0, 1]) ** 2 + (y1 - TR[1, 1]) ** 2 + (y2 - TR[2, 1]) ** 2
          + (z0 - TR[0, 2]) ** 2 + (z1 - TR[1, 2]) ** 2 + (z2 - TR[2, 2]) ** 2)
    # The angle of R_a^T R_b from the Frobenius distance |R_a - R_b| = 2 sqrt(2) sin(angle / 2);
    # asin by its series where that is exact to rounding (s < 1e-3: next term below 1e-19 s).
    s = min(math.sqrt(f2) * (1.0 / (2.0 * math.sqrt(2.0))), 1.0)
    if s < 1e-3:
        s2 = s * s
        ang = s + s * s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0))
    else:
        ang = math.asin(s)
    return math.sqrt(e0 * e0 + e1 * e1 + e2 * e2), 2.0 * ang


@_kernel
def limits_and_errors(a, ca, sa, d, off, b, lo, hi, q, filled, Tp, TR, ref, has_ref):
    """Map the slots into the joint limits and measure them by FK, in place.

    Args:
        a, ca, sa, d, off: DH a, cos alpha, sin alpha, d, theta offset, each (6,).
        b: The tool point in frame 6, (3,) [m].
        lo, hi: Joint limits, (6,) [rad].
        q: Slot joint vectors (n, 8, 6) [rad], mapped in place (see core.into_limits).
        filled: (n, 8) whether the slot holds a candidate (others are left alone).
        Tp, TR: Requested tool points in frame 0 (n, 3) [m] and tool rotations in frame 0 times
            the tool rotation's transpose (n, 3, 3) (see :func:`_fk_error`).
        ref: Reference vectors (n, 6) for the 2*pi-equivalents (mid-range when not ``has_ref``).

    Returns:
        ``(within, dp, dr)``: (n, 8) bool and the FK position [m] and orientation [rad] errors
        (n, 8) (NaN for empty slots).
    """
    n, m = q.shape[0], q.shape[1]
    within = np.zeros((n, m), dtype=np.bool_)
    dp = np.full((n, m), np.nan)
    dr = np.full((n, m), np.nan)
    S = np.empty((2, 6))
    for i in range(n):
        for s in range(m):
            if not filled[i, s]:
                continue
            fit_all = True
            for j in range(6):
                mid = ref[i, j] if has_ref else 0.5 * (lo[j] + hi[j])
                x, fit = _into_limits(q[i, s, j], mid, lo[j], hi[j])
                q[i, s, j] = x
                fit_all &= fit
            within[i, s] = fit_all
            dp[i, s], dr[i, s] = _fk_error(a, ca, sa, d, off, b, q[i, s], Tp[i], TR[i], S)
    return within, dp, dr


@_helper
def _into_limits(x, mid, lo, hi):
    """The 2*pi-equivalent of x within [lo, hi] nearest to mid, and whether there is one.

    Where none is, x wrapped to [-pi, pi] (see core.into_limits; tolerance 1e-9 rad).
    """
    tol = 1e-9
    near = mid + _wrap(x - mid)
    if lo - tol <= near <= hi + tol:  # the usual case: no whole turn to add
        return min(max(near, lo), hi), True
    up = near + TWO_PI * max(math.ceil((lo - tol - near) / TWO_PI), 0.0)
    down = up - TWO_PI * max(math.ceil((up - hi - tol) / TWO_PI), 0.0)
    if lo - tol <= down <= hi + tol:
        return min(max(down, lo), hi), True
    return _wrap(x), False


@_helper
def pose_frame(Ti, Tbi, Bi, BRt, wrist6, z6, O, A, R06, w, z, ld, Tp, TR):
    """One tool pose Ti (4, 4) as the solvers' targets, written into the (3,)/(3, 3) arrays.

    ``R06`` frame 6's rotation in frame 0 (Tb^-1 Ti B^-1), ``w`` = W - O, ``z`` axis 6, ``ld`` the
    unit direction of the line of elbow points (w x z), ``Tp``, ``TR`` the FK check's target
    (see :func:`_fk_error`); ``A`` (3, 4) is scratch. Returns False where w x z = 0 (no line).
    """
    for r in range(3):
        for c in range(4):
            A[r, c] = Tbi[r, 0] * Ti[0, c] + Tbi[r, 1] * Ti[1, c] + (
                Tbi[r, 2] * Ti[2, c]) + Tbi[r, 3] * Ti[3, c]
    for r in range(3):
        Tp[r] = A[r, 3]
        for c in range(3):
            R06[r, c] = A[r, 0] * Bi[0, c] + A[r, 1] * Bi[1, c] + A[r, 2] * Bi[2, c]
            TR[r, c] = A[r, 0] * BRt[0, c] + A[r, 1] * BRt[1, c] + A[r, 2] * BRt[2, c]
        p = A[r, 0] * Bi[0, 3] + A[r, 1] * Bi[1, 3] + A[r, 2] * Bi[2, 3] + A[r, 3]
        w[r] = R06[r, 0] * wrist6[0] + R06[r, 1] * wrist6[1] + R06[r, 2] * wrist6[2] + p - O[r]
    for r in range(3):
        z[r] = R06[r, 0] * z6[0] + R06[r, 1] * z6[1] + R06[r, 2] * z6[2]
    L0 = w[1] * z[2] - w[2] * z[1]
    L1 = w[2] * z[0] - w[0] * z[2]
    L2 = w[0] * z[1] - w[1] * z[0]
    nL = math.sqrt(L0 * L0 + L1 * L1 + L2 * L2)
    if not nL > 0.0:
        return False
    ld[0], ld[1], ld[2] = L0 / nL, L1 / nL, L2 / nL
    return True


@_helper
def fill_slots(q, within, dp, dr, seed, has_seed, lo, hi, a, ca, sa, d, off, b, Tp, TR, S,
               pos_tol, ori_tol):
    """Map a pose's 8 slots q (8, 6) into the limits and measure them by FK, in place.

    ``seed`` (6,) picks the 2*pi-equivalents when ``has_seed`` (else mid-range). Returns
    whether every slot meets the bounds ``pos_tol`` [m] and ``ori_tol`` [rad].
    """
    good = True
    for s in range(8):
        fit_all = True
        for j in range(6):
            mid = seed[j] if has_seed else 0.5 * (lo[j] + hi[j])
            x, fit = _into_limits(q[s, j], mid, lo[j], hi[j])
            q[s, j] = x
            fit_all &= fit
        within[s] = fit_all
        ep, er = _fk_error(a, ca, sa, d, off, b, q[s], Tp, TR, S)
        dp[s], dr[s] = ep, er
        if not (ep <= pos_tol and er <= ori_tol):
            good = False
    return good


@_kernel
def analytic_generic(h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, c56, singular_tol, wrist6, z6,
                     Tbi, Bi, a, ca, sa, d, off, b, BRt, lo, hi, pos_tol, ori_tol,
                     T, seed, has_seed, q, within, dp, dr):
    """The closed form (see hiika.analytic) for the generic poses of a batch, in one pass.

    A pose is generic when none of the closed form's special cases applies: it is within reach
    with a line that crosses the sphere well away from its tangent, neither elbow point is on
    axis 1 or at full stretch, no solution is within ``singular_tol`` of a singular set, and all
    8 solutions meet the FK bounds. For those, the 8 slots are filled here: ``q`` (n, 8, 6) [rad]
    mapped into the limits, ``within``, ``dp`` [m], ``dr`` [rad] (n, 8). Every other pose is
    returned as special, its outputs unspecified, for the general (numpy) path.

    Args:
        h, hs, O, E0, p45, ua, ub, vs, d3, d5, singular_tol: As :func:`complete_batch`.
        c56: (E - W) . z6 [m]; wrist6, z6: W and axis 6 in frame 6, (3,) each.
        Tbi, Bi: inverses of T_world_base and T_6_tool, (4, 4).
        a, ca, sa, d, off, b, lo, hi: As :func:`limits_and_errors`; BRt the tool rotation's
            transpose, (3, 3).
        pos_tol, ori_tol: The accuracy bounds [m], [rad].
        T: Tool poses (n, 4, 4); seed (n, 6) when ``has_seed``.

    Returns:
        ``special`` (n,) bool.
    """
    n = T.shape[0]
    special = np.zeros(n, dtype=np.bool_)
    q12 = np.empty((1, 2, 2))
    cs12 = np.empty((1, 2, 4))
    q34 = np.empty((1, 2, 2))
    cs34 = np.empty((1, 2, 4))
    A = np.empty((3, 4))
    R06 = np.empty((3, 3))
    Tp = np.empty(3)
    TR = np.empty((3, 3))
    w = np.empty(3)
    ld = np.empty(3)
    S = np.empty((2, 6))
    pel = np.empty(3)
    for r in range(3):
        pel[r] = E0[r] - O[r]
    scale = d3 + d5
    tol = 1e-9 * scale
    z = np.empty(3)
    for i in range(n):
        if not pose_frame(T[i], Tbi, Bi, BRt, wrist6, z6, O, A, R06, w, z, ld, Tp, TR):
            special[i] = True
            continue
        z0, z1, z2 = z[0], z[1], z[2]
        # The line of elbow points and the sphere |E - O| = d3 (see core.reach_reasons).
        ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
        nw = math.sqrt(ww)
        kw = 0.5 * (d3 * d3 + nw * nw - d5 * d5)
        wz = w[0] * z0 + w[1] * z1 + w[2] * z2
        kz = wz + c56
        zz = z0 * z0 + z1 * z1 + z2 * z2
        det = ww * zz - wz * wz
        if (nw > d3 + d5 + tol or nw < abs(d3 - d5) - tol or not det > 1e-24 * max(ww, 1e-300)
                or abs(nw - (d3 + d5)) <= 1e-12 * scale or abs(nw - abs(d3 - d5)) <= 1e-12 * scale):
            special[i] = True  # out of reach, or at full stretch / fully folded
            continue
        al = (kw * zz - kz * wz) / det
        be = (kz * ww - kw * wz) / det
        P0 = al * w[0] + be * z0
        P1 = al * w[1] + be * z1
        P2 = al * w[2] + be * z2
        t2 = d3 * d3 - (P0 * P0 + P1 * P1 + P2 * P2)
        t = math.sqrt(t2) if t2 > 0.0 else 0.0
        if t < 1e-4 * d3:  # near the tangent: the general path polishes (q1, q2)
            special[i] = True
            continue
        bad = False
        for e in range(2):
            sg = t if e == 0 else -t
            Ex, Ey, Ez = P0 + sg * ld[0], P1 + sg * ld[1], P2 + sg * ld[2]
            gam2 = _sp2(hs, ax, 0, 1, pel, Ex, Ey, Ez, q12, cs12, 0)
            Eh = Ex * h[0, 0] + Ey * h[0, 1] + Ez * h[0, 2]
            x0, x1, x2 = Ex - Eh * h[0, 0], Ey - Eh * h[0, 1], Ez - Eh * h[0, 2]
            if gam2 < -(1e-12 * d3) ** 2 or math.sqrt(x0 * x0 + x1 * x1 + x2 * x2) <= 1e-13 * d3:
                bad = True  # shoulder subproblem at its limit, or E on axis 1 (q1 free)
                break
            for col in range(2):
                slot = 4 * e + 2 * col
                ok, f = _complete_one(
                    h, hs, ax, O, E0, p45, ua, ub, vs, d3, d5, singular_tol, w, R06, ld,
                    q12[0, col, 0], q12[0, col, 1], cs12[0, col, 0], cs12[0, col, 1],
                    cs12[0, col, 2], cs12[0, col, 3], seed[i, 2] if has_seed else 0.0,
                    has_seed, q[i, slot:slot + 2], q34, cs34)
                if not ok or f != 0:
                    bad = True
                    break
            if bad:
                break
        if bad:
            special[i] = True
            continue
        bad = not fill_slots(q[i], within[i], dp[i], dr[i], seed[i] if has_seed else seed[0],
                             has_seed, lo, hi, a, ca, sa, d, off, b, Tp, TR, S, pos_tol, ori_tol)
        special[i] = bad
    return special


@_kernel
def pose_faults(T, tol):
    """The first pose of T (n, 4, 4) failing each rigid-transform condition, or -1 (4,).

    The conditions, in the order :func:`hiika.kinematics.check_poses` reports them: a
    non-finite value; a bottom row off (0, 0, 0, 1) by more than ``tol``; a rotation block with
    |R^T R - I| > tol (or NaN); det R < 0.
    """
    first = np.full(4, -1, dtype=np.int64)
    for i in range(T.shape[0]):
        finite = True
        for r in range(4):
            for c in range(4):
                finite &= math.isfinite(T[i, r, c])
        bottom = (abs(T[i, 3, 0]) > tol or abs(T[i, 3, 1]) > tol or abs(T[i, 3, 2]) > tol
                  or abs(T[i, 3, 3] - 1.0) > tol)
        ortho = True  # every |c_a . c_b - delta_ab| <= tol (NaN fails)
        for a in range(3):
            for b in range(a, 3):
                x = T[i, 0, a] * T[i, 0, b] + T[i, 1, a] * T[i, 1, b] + T[i, 2, a] * T[i, 2, b]
                if a == b:
                    x -= 1.0
                ortho &= abs(x) <= tol
        R = T[i]
        det = (R[0, 0] * (R[1, 1] * R[2, 2] - R[2, 1] * R[1, 2])
               + R[1, 0] * (R[2, 1] * R[0, 2] - R[0, 1] * R[2, 2])
               + R[2, 0] * (R[0, 1] * R[1, 2] - R[1, 1] * R[0, 2]))
        for k, bad in enumerate((not finite, bottom, not ortho, det < 0)):
            if bad and first[k] < 0:
                first[k] = i
    return first
