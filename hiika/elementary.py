"""Elementary compiled maths of every kernel: the package's numba decorator, atan2 and cos/sin.

``atan2`` and ``cos_sin`` are compiled polynomial forms (Cephes' atan, fdlibm's kernels), within
2 ulp and 1.2e-16 of libm (tested on a million arguments each) and cheaper than the libm calls
they replace; ``wrap`` maps an angle to [-pi, pi]. The arithmetic is IEEE double precision:
no fast-math reassociation anywhere in the package's kernels.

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


#: Decorators of the package's compiled kernels and of the small functions LLVM inlines into
#: their callers.
kernel = compiled()
helper = compiled(inline=True)


# atan(x) for x >= 0 as in Cephes (atan.c): reduction to |x| <= 0.66, then a rational
# approximation; with the division in atan2, within 2 ulp of math.atan2 (checked by the tests on
# millions of random arguments) and half its time, the most frequent function of these kernels.
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float(pi/2)
_AP = (-8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
       -1.228866684490136173410e2, -6.485021904942025371773e1)
_AQ = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
       4.853903996359136964868e2, 1.945506571482613964425e2)


@helper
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


@helper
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


@helper
def cos_sin(x):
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


@helper
def wrap_angle(x):
    """x wrapped to [-pi, pi] (the nearest whole-turn equivalent of 0)."""
    return x - TWO_PI * np.rint(x * (1.0 / TWO_PI))


@kernel
def wrapped_gap(a, b):
    """max_j |wrap(a_j - b_j)| of each row of a and b (k, m) [rad], shape (k,); NaN stays NaN."""
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        g = 0.0
        for j in range(a.shape[1]):
            d = abs(wrap_angle(a[i, j] - b[i, j]))
            if d > g or d != d:
                g = d
        out[i] = g
    return out
