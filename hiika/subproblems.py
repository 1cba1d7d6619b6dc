"""Rotations and the Paden-Kahan subproblems: compiled for one vector, vectorised for stacks.

The compiled forms (:func:`rot_about`, :func:`sp1_args_about`, :func:`sp2_about`) rotate about
the arm's own axes, given with codes that make a rotation about a coordinate axis exact; the
kernels of every solver use them. The vectorised forms work on stacks (vectors (k, 3), angles
(k,), rotations (k, 3, 3)) for the special poses handled in numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .elementary import atan2, helper

FloatArray = NDArray[np.float64]
Comps = tuple[FloatArray, FloatArray, FloatArray]


#: Stack length from which the component-wise forms are used (numpy broadcasts a short trailing
#: axis row by row; below this the fixed cost of more calls dominates).
_LONG = 32


def rotation(h: FloatArray, theta: FloatArray) -> FloatArray:
    """Rotation matrices about the unit axis ``h`` (3,) by ``theta`` (k,) [rad], shape (k, 3, 3)."""
    c, s = np.cos(theta), np.sin(theta)
    K = np.array([[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]])
    K2 = K @ K
    if theta.shape[0] < _LONG:
        return np.eye(3) + s[:, None, None] * K + (1.0 - c)[:, None, None] * K2
    # Entry by entry on long stacks (numpy broadcasts a short trailing axis row by row):
    # (I + s K) + (1 - c) K^2, the same rounding.
    out = np.empty((theta.shape[0], 3, 3))
    omc = 1.0 - c
    for i in range(3):
        for j in range(3):
            x = s * K[i, j]
            x += 1.0 if i == j else 0.0
            x += omc * K2[i, j]
            out[:, i, j] = x
    return out


def outer3(x: FloatArray, h: FloatArray) -> FloatArray:
    """``np.multiply.outer(x, h)`` for x (k,) and h (3,), shape (k, 3), one column at a time."""
    if x.shape[0] < _LONG:
        return np.multiply.outer(x, h)
    out = np.empty((x.shape[0], 3))
    for i in range(3):
        np.multiply(x, h[i], out=out[:, i])
    return out


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross product of 3-vectors along the last axis (broadcasting), without np.cross overhead."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    x = a1 * b2 - a2 * b1
    out = np.empty((*np.shape(x), 3))
    out[..., 0] = x
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def dot3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Dot product of 3-vectors along the last axis (broadcasting), shape (...,).

    The same sum, in the same order, as ``np.sum(a * b, axis=-1)`` (so the same rounding), in
    a fifth of the time on long stacks: numpy reduces a short last axis row by row.
    """
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm3(v: FloatArray) -> FloatArray:
    """Euclidean norm of 3-vectors along the last axis, as ``np.linalg.norm(v, axis=-1)``."""
    return np.sqrt(dot3(v, v))


def sp1(h: FloatArray, p: FloatArray, q: FloatArray | Comps) -> FloatArray:
    """Angle that rotates ``p`` onto ``q`` about the unit axis ``h`` (3,), shape (k,) [rad].

    ``p`` and ``q`` are (k, 3) or (3,); only their components normal to ``h`` matter. Where both
    are zero the angle is undefined and 0 is returned.
    """
    return np.arctan2(*_sp1_args(h, p, q))


def _sp1_args(
    h: FloatArray, p: FloatArray, q: FloatArray | Comps
) -> tuple[FloatArray, FloatArray]:
    """The arctan2 arguments of :func:`sp1`: ((p' x q') . h, p' . q') for p', q' normal to h.

    ``q`` may be given as its three components (each (k,)).
    """
    nz = np.flatnonzero(h)
    if isinstance(q, tuple):
        if not (nz.size == 1 and abs(float(h[nz[0]])) == 1.0) and p.ndim == 2:
            q = np.stack(q, axis=-1)
    elif p.ndim == 1 and q.ndim == 1:
        nz = nz[:0]  # two single vectors: the general form
    if nz.size == 1 and abs(float(h[nz[0]])) == 1.0:
        # Axis along a coordinate: the projections drop one component, the triple product is
        # one component of the cross product; the same rounding as the general form below.
        m = int(nz[0])
        j, k = (m + 1) % 3, (m + 2) % 3
        pj, pk = (p[..., j], p[..., k])
        qj, qk = (q[j], q[k]) if isinstance(q, tuple) else (q[..., j], q[..., k])
        y = pj * qk - pk * qj
        if float(h[m]) < 0:
            y = -y
        x = pj * qj + pk * qk if j < k else pk * qk + pj * qj
        return y, x
    if p.ndim == 1 and (isinstance(q, tuple) or q.ndim == 2):
        # A fixed p: with p' normal to h, (p' x q') . h = q . (h x p') and p' . q' = q . p'
        # up to rounding (the dropped terms carry the factor p' . h, zero but for rounding):
        # two dot products with constant vectors.
        pp = p - (p @ h) * h
        a = cross(h, pp)
        if isinstance(q, tuple):
            return (q[0] * a[0] + q[1] * a[1] + q[2] * a[2],
                    q[0] * pp[0] + q[1] * pp[1] + q[2] * pp[2])
        return q @ a, q @ pp
    assert not isinstance(q, tuple)
    pp = p - outer3(p @ h, h) if p.ndim == 2 else p - (p @ h) * h
    qq = q - outer3(q @ h, h) if q.ndim == 2 else q - (q @ h) * h
    return cross(pp, qq) @ h, dot3(pp, qq)


def sp1_cs(
    h: FloatArray, p: FloatArray, q: FloatArray | Comps
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`sp1` with the cosine and sine of the angle, each (k,).

    Cosine and sine come from the two arguments of the arctan2 (divided by their length), not
    from a trigonometric round trip: within a few units of rounding of cos and sin of the angle.
    Where the angle is undefined (0 returned) they are 1 and 0.
    """
    y, x = _sp1_args(h, p, q)
    nrm = np.sqrt(x * x + y * y)
    zero = nrm == 0.0
    inv = 1.0 / np.where(zero, 1.0, nrm)
    c = np.where(zero, 1.0, x * inv)
    s = y * inv
    return np.arctan2(y, x), c, s


def sp2_cs(
    ha: FloatArray, hb: FloatArray, p: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[FloatArray, ...]]:
    """:func:`sp2` plus ``(cos qa, sin qa, cos qb, sin qb)``, each (k, 2) (see :func:`sp1_cs`)."""
    return _sp2(ha, hb, p, r, True)


def sp2(
    ha: FloatArray, hb: FloatArray, p: FloatArray, r: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Both solutions of ``R(ha, qa) R(hb, qb) p = r`` for axes through one point.

    Args:
        ha, hb: Unit axes (3,), not parallel.
        p: Point to move, relative to the axes' common point, (3,).
        r: Targets, (k, 3), with |r| = |p|.

    Returns:
        ``(qa, qb, gamma, gamma2)``: qa, qb of shape (k, 2) [rad] for the branches
        gamma >= 0 (column 0) and gamma < 0 (column 1); ``gamma`` (k,) the non-negative root of
        ``gamma2`` (k,), the squared out-of-plane component of the intermediate point (negative
        when there is no solution; the caller decides with its tolerance).
    """
    qa, qb, gamma, gamma2, _ = _sp2(ha, hb, p, r, False)
    return qa, qb, gamma, gamma2


def _sp2(
    ha: FloatArray, hb: FloatArray, p: FloatArray, r: FloatArray, with_cs: bool
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[FloatArray, ...]]:
    """:func:`sp2`, and the cosines and sines when ``with_cs``."""
    n = cross(ha, hb)
    cth = float(ha @ hb)
    den = 1.0 - cth * cth
    ra, pb = r @ ha, float(p @ hb)
    alpha = (ra - cth * pb) / den
    beta = (pb - cth * ra) / den
    # gamma^2 |n|^2 is |c|^2 minus the in-plane part. Computed that way it cancels badly when
    # gamma is small (a near-singular pose): use the parts normal to each axis instead, which are
    # preserved by the rotations, |c x ha| = |r x ha| and |c x hb| = |p x hb|:
    #   gamma^2 |n|^2 = |r x ha|^2 - beta^2 |n|^2 = |p x hb|^2 - alpha^2 |n|^2,
    # and take the form that subtracts the smaller term.
    nn = float(n @ n)
    rxa = cross(r, ha)
    via_a = dot3(rxa, rxa) / nn - beta**2
    pxb = cross(p, hb)
    via_b = float(pxb @ pxb) / nn - alpha**2
    gamma2 = np.where(beta**2 <= alpha**2, via_a, via_b)
    gamma = np.sqrt(np.maximum(gamma2, 0.0))
    qa = np.empty((r.shape[0], 2))
    qb = np.empty((r.shape[0], 2))
    base = outer3(alpha, ha) + outer3(beta, hb)
    if not with_cs:
        for col, sign in enumerate((1.0, -1.0)):
            c = base + outer3(sign * gamma, n)
            qb[:, col] = sp1(hb, p, c)
            qa[:, col] = sp1(ha, c, r)
        return qa, qb, gamma, gamma2, ()
    # Stored column by column ((2, k), returned as (k, 2) views): a caller that wants the
    # columns one after the other gets them without a copy.
    cs = tuple(np.empty((2, r.shape[0])).T for _ in range(4))
    for col, sign in enumerate((1.0, -1.0)):
        c = base + outer3(sign * gamma, n)
        qb[:, col], cs[2][:, col], cs[3][:, col] = sp1_cs(hb, p, c)
        qa[:, col], cs[0][:, col], cs[1][:, col] = sp1_cs(ha, c, r)
    return qa, qb, gamma, gamma2, cs


@helper
def rot_about(H, ax, i, c, s, v0, v1, v2):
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


@helper
def sp1_args_about(H, ax, i, p0, p1, p2, q0, q1, q2):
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


@helper
def unit_cs(y, x):
    """Cosine and sine of atan2(y, x) from its arguments; (1, 0) where both are zero."""
    nrm = math.sqrt(x * x + y * y)
    if nrm == 0.0:
        return 1.0, 0.0
    inv = 1.0 / nrm
    return x * inv, y * inv


@helper
def sp2_about(H, ax, ia, ib, p, r0, r1, r2, out_q, out_cs, row):
    """Both solutions of R(ha, qa) R(hb, qb) p = r into out_q[row, col, 0:2] = (qa, qb).

    The axes are ha = H[ia], hb = H[ib] (codes ``ax`` as in :func:`rot_about`).

    ``out_cs[row, col]`` gets (cos qa, sin qa, cos qb, sin qb). Returns gamma^2 (negative when
    there is no solution), computed as in :func:`sp2`.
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
        y, x = sp1_args_about(H, ax, ib, p[0], p[1], p[2], c0, c1, c2)
        out_q[row, col, 1] = atan2(y, x)
        out_cs[row, col, 2], out_cs[row, col, 3] = unit_cs(y, x)
        y, x = sp1_args_about(H, ax, ia, c0, c1, c2, r0, r1, r2)
        out_q[row, col, 0] = atan2(y, x)
        out_cs[row, col, 0], out_cs[row, col, 1] = unit_cs(y, x)
    return gamma2
