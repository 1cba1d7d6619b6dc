"""Blended corners: a curvature-continuous curve, in position and orientation, inside a ball.

A waypoint with a blend radius r, whose incoming and outgoing segments both translate and meet
at a corner, is replaced by a curve from ``P1 = P - r u_in`` to ``P2 = P + r u_out`` (``P`` the
waypoint's position, ``u_in``, ``u_out`` the unit directions of the segments):

- Position: the quintic Bezier curve with control points ``P1, P1 + (r/2) u_in, P, P,
  P2 - (r/2) u_out, P2``. Its first derivative at each end is along the segment (tangent
  continuity) and its second derivative there is zero (``B0 - 2 B1 + B2 = 0``), so the curvature
  is zero at both ends, as on the lines: the path is curvature-continuous (G2). All control
  points lie in the ball of radius r about P, so the curve does too (convex hull). By symmetry
  its point nearest the corner is the middle, ``B(1/2) = P + (7 r / 64) (u_out - u_in)``.
- Orientation: as Pilz (MoveIt) blends two motions, the incoming slerp and the outgoing slerp
  are blended with a quintic smoothstep weight ``w(t) = 10 t^3 - 15 t^4 + 6 t^5`` of the curve
  parameter. Each slerp is evaluated where the curve point projects onto its own line, so that
  at the zone's ends the orientation, as a function of arc length, agrees with the line's to
  the second derivative (the projection's first derivative is 1 and its second is 0 there, and
  ``w``, ``w'``, ``w''`` vanish): the orientation is C2 across the zone's ends as well.

Radii are reduced so that blends never overlap: at most half of each neighbouring segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hiika import rotation_exp, rotation_log

from .types import FloatArray

#: The largest distance between the blend curve and the chord between consecutive samples [m]:
#: far below any precision a plan is asked for (the default is 1e-3 m), so that the straight
#: steps between samples may stand for the curve in the precision checks.
BLEND_CHORD_TOLERANCE = 1e-6  # m

#: Directions closer than this angle [rad] are collinear: the corner needs no position blend.
COLLINEAR_ANGLE = 1e-9

#: |u_in + u_out| below this: the path reverses at the waypoint, where the tool must stop anyway
#: (the curve would have a cusp), so the corner is not blended.
REVERSAL = 1e-6

#: Bernstein coefficients binom(5, k).
_BINOM5 = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])


@dataclass(frozen=True)
class BlendCorner:
    """One blended corner: the curve replacing waypoint ``waypoint``'s corner.

    Attributes:
        waypoint: The request waypoint blended.
        radius: The radius used [m], > 0.
        position: The waypoint's position P, shape (3,) [m].
        u_in: Unit direction of the incoming segment, shape (3,).
        u_out: Unit direction of the outgoing segment, shape (3,).
        length_in: Length of the incoming segment [m].
        length_out: Length of the outgoing segment [m].
        R_prev: Rotation of the previous waypoint, shape (3, 3).
        rel_in: ``log(R_prev^T R)``, the incoming slerp's rotation vector, shape (3,) [rad].
        R: Rotation of the waypoint, shape (3, 3).
        rel_out: ``log(R^T R_next)``, the outgoing slerp's rotation vector, shape (3,) [rad].
    """

    waypoint: int
    radius: float
    position: FloatArray
    u_in: FloatArray
    u_out: FloatArray
    length_in: float
    length_out: float
    R_prev: FloatArray
    rel_in: FloatArray
    R: FloatArray
    rel_out: FloatArray

    @property
    def control_points(self) -> FloatArray:
        """The Bezier control points, shape (6, 3) [m]."""
        P, r = self.position, self.radius
        P1, P2 = P - r * self.u_in, P + r * self.u_out
        return np.stack([P1, P1 + 0.5 * r * self.u_in, P, P, P2 - 0.5 * r * self.u_out, P2])

    @property
    def fraction_start(self) -> float:
        """Where the zone starts on the incoming segment (fraction of its length)."""
        return 1.0 - self.radius / self.length_in

    @property
    def fraction_end(self) -> float:
        """Where the zone ends on the outgoing segment (fraction of its length)."""
        return self.radius / self.length_out

    @property
    def deviation(self) -> float:
        """Distance of the curve from the waypoint [m]: that of its middle point."""
        return float(np.linalg.norm(positions(self, np.array([0.5]))[0] - self.position))


def positions(c: BlendCorner, t: FloatArray) -> FloatArray:
    """The curve's points at parameters t in [0, 1], shape (k, 3) [m]."""
    t = np.asarray(t, dtype=np.float64).reshape(-1, 1)
    k = np.arange(6)
    basis = _BINOM5 * t**k * (1.0 - t) ** (5 - k)
    return basis @ c.control_points


def smoothstep(t: FloatArray) -> FloatArray:
    """The quintic smoothstep ``10 t^3 - 15 t^4 + 6 t^5``: 0 to 1 with zero first and second
    derivatives at both ends."""
    t = np.asarray(t, dtype=np.float64)
    return t**3 * (10.0 + t * (-15.0 + 6.0 * t))


def poses(c: BlendCorner, t: FloatArray) -> FloatArray:
    """The blended poses at curve parameters t in [0, 1], shape (k, 4, 4) [m].

    The orientation blends the incoming slerp, evaluated at the point's projection on the
    incoming line, and the outgoing slerp at its projection on the outgoing line, with weight
    :func:`smoothstep` (t).
    """
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    x = positions(c, t)
    P, r = c.position, c.radius
    along_in = (x - (P - r * c.u_in)) @ c.u_in  # distance past P1 along the incoming line
    along_out = (x - (P + r * c.u_out)) @ c.u_out  # distance past P2 along the outgoing line
    f_in = (c.length_in - r + along_in) / c.length_in
    f_out = (r + along_out) / c.length_out
    R_in = c.R_prev @ rotation_exp(f_in[:, None] * c.rel_in)
    R_out = c.R @ rotation_exp(f_out[:, None] * c.rel_out)
    rel = rotation_log(np.swapaxes(R_in, 1, 2) @ R_out)
    out = np.zeros((t.shape[0], 4, 4))
    out[:, :3, :3] = R_in @ rotation_exp(smoothstep(t)[:, None] * rel)
    out[:, :3, 3] = x
    out[:, 3, 3] = 1.0
    return out


def sample_parameters(c: BlendCorner, max_step_translation: float,
                      max_step_rotation: float) -> FloatArray:  # fmt: skip
    """Equally spaced curve parameters from 0 to 1, an even number of steps, shape (k + 1,).

    The steps keep the bounds: the chord between samples is at most ``max_step_translation``
    (``|B'| <= 5 r / 2`` by the derivative's control points), its distance from the curve at
    most :data:`BLEND_CHORD_TOLERANCE` (``B''(t) = 30 r t (1 - t) (t u_out - (1 - t) u_in)``,
    so ``|B''| <= 7.5 r``; a chord between parameters h apart is within ``h^2 max|B''| / 8`` of
    the curve), and the rotation between samples
    at most ``max_step_rotation`` (checked on the samples, refined until it holds).
    """
    r = c.radius
    n = max(2.5 * r / max_step_translation, math.sqrt(7.5 * r / (8.0 * BLEND_CHORD_TOLERANCE)))
    steps = 2 * max(1, math.ceil(n / 2))
    for _ in range(8):
        t = np.linspace(0.0, 1.0, steps + 1)
        R = poses(c, t)[:, :3, :3]
        Rd = np.swapaxes(R[:-1], 1, 2) @ R[1:]
        worst = float(np.max(np.linalg.norm(rotation_log(Rd), axis=1)))
        if worst <= max_step_rotation:
            return t
        steps = 2 * math.ceil(steps * 1.05 * worst / max_step_rotation / 2)
    return t  # pragma: no cover (the rotation is smooth in t: the refinement converges at once)


def corner(waypoint: int, radius: float, T_prev: FloatArray, T: FloatArray,
           T_next: FloatArray) -> BlendCorner:  # fmt: skip
    """The blended corner at T between T_prev and T_next (poses (4, 4) [m]), radius [m]."""
    d_in, d_out = T[:3, 3] - T_prev[:3, 3], T_next[:3, 3] - T[:3, 3]
    L_in, L_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
    rel_in = rotation_log((T_prev[:3, :3].T @ T[:3, :3])[None])[0]
    rel_out = rotation_log((T[:3, :3].T @ T_next[:3, :3])[None])[0]
    return BlendCorner(waypoint, float(radius), T[:3, 3].copy(), d_in / L_in, d_out / L_out,
                       L_in, L_out, T_prev[:3, :3].copy(), rel_in, T[:3, :3].copy(),
                       rel_out)  # fmt: skip


def corner_angle(T_prev: FloatArray, T: FloatArray, T_next: FloatArray) -> float:
    """The angle between the incoming and outgoing directions at T [rad] (poses (4, 4))."""
    d_in, d_out = T[:3, 3] - T_prev[:3, 3], T_next[:3, 3] - T[:3, 3]
    cross = float(np.linalg.norm(np.cross(d_in, d_out)))
    return math.atan2(cross, float(d_in @ d_out))


def rotation_rate_change(T_prev: FloatArray, T: FloatArray, T_next: FloatArray) -> float:
    """How much the rotation per metre changes at T [rad/m] (poses (4, 4), translating segments).

    Each slerp turns at a constant rate in the moving tool frame, ``log(R_a^T R_b) / L``; at T
    both are expressed in T's frame.
    """
    L_in = float(np.linalg.norm(T[:3, 3] - T_prev[:3, 3]))
    L_out = float(np.linalg.norm(T_next[:3, 3] - T[:3, 3]))
    rel_in = rotation_log((T_prev[:3, :3].T @ T[:3, :3])[None])[0]
    rel_out = rotation_log((T[:3, :3].T @ T_next[:3, :3])[None])[0]
    return float(np.linalg.norm(rel_in / L_in - rel_out / L_out))


def usable_radii(K: FloatArray, requested: FloatArray, names: list[int],
                 segment_names: list[tuple[int, int]],
                 min_length: float) -> tuple[FloatArray, tuple[str, ...]]:  # fmt: skip
    """The radius each waypoint is blended with (0: passed exactly), and why some are reduced.

    Args:
        K: The (merged) waypoints, shape (M, 4, 4) [m].
        requested: Requested radius of each, shape (M,) [m], >= 0.
        names: The request index of each, for the warnings (M,).
        segment_names: The request indices (a, b) of each segment's ends, (M - 1,).
        min_length: Segments shorter than this [m] do not translate: no blend next to them.

    Returns:
        The radii, shape (M,) [m]: 0 at the first and last waypoint, at a waypoint with no
        corner (collinear segments turning at the same rate), next to a segment that does not
        translate and at a reversal; else the requested one, reduced to half of each
        neighbouring segment. The warnings name the waypoint, e.g. ``"waypoint 3: blend radius
        reduced from 0.02 m to 0.012 m (half of segment 3-4)"``.
    """
    M = K.shape[0]
    radii = np.zeros(M)
    warnings: list[str] = []
    lengths = np.linalg.norm(np.diff(K[:, :3, 3], axis=0), axis=1)
    for k in range(1, M - 1):
        r = float(requested[k])
        if r <= 0.0:
            continue
        name = names[k]
        still = [i for i in (k - 1, k) if lengths[i] < min_length]
        if still:
            a, b = segment_names[still[0]]
            warnings.append(f"waypoint {name}: not blended: segment {a}-{b} does not translate")
            continue
        angle = corner_angle(K[k - 1], K[k], K[k + 1])
        if angle <= COLLINEAR_ANGLE and rotation_rate_change(K[k - 1], K[k], K[k + 1]) <= 1e-9:
            continue  # no corner, in position or in orientation: nothing to round
        if math.pi - angle < REVERSAL:
            warnings.append(f"waypoint {name}: not blended: the path reverses there")
            continue
        i = k - 1 if lengths[k - 1] <= lengths[k] else k
        half = 0.5 * float(lengths[i])
        if r > half:
            a, b = segment_names[i]
            warnings.append(f"waypoint {name}: blend radius reduced from {r:.6g} m to "
                            f"{half:.6g} m (half of segment {a}-{b})")  # fmt: skip
            r = half
        radii[k] = r
    return radii, tuple(warnings)
