"""Vectorised rotation subproblems (Paden-Kahan) shared by the solvers.

Every function works on stacks: vectors (k, 3), angles (k,), rotations (k, 3, 3).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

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
