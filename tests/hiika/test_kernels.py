"""The compiled kernels: their elementary functions against libm, the generic closed-form pass
against the general path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import hiika
from hiika import kernels
from hiika.analytic import solve_analytic, solve_analytic_generic
from hiika.core import ORIENTATION_TOL, POSITION_TOL, targets

from .conftest import near_singular, wrapped


@njit(cache=False)
def _atan2_all(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = kernels.atan2(y[i], x[i])
    return out


@njit(cache=False)
def _cos_sin_all(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.empty(x.shape[0]), np.empty(x.shape[0])
    for i in range(x.shape[0]):
        c[i], s[i] = kernels._cos_sin(x[i])
    return c, s


def test_atan2_is_within_two_ulp_of_libm_over_all_magnitudes_and_quadrants() -> None:
    rng = np.random.default_rng(5)
    n = 1_000_000
    y = rng.standard_normal(n) * np.exp(rng.uniform(-30, 30, n))
    x = rng.standard_normal(n) * np.exp(rng.uniform(-30, 30, n))
    # The reduction's break points (tan(3 pi / 8), 0.66) and the axes.
    t = np.concatenate([np.full(1000, 2.414213562373095), np.full(1000, 0.66), np.ones(1000)])
    t *= 1.0 + rng.uniform(-1e-9, 1e-9, t.size)
    y = np.concatenate([y, t, -t, np.ones(4), [0.0, -0.0, 0.0, -0.0]])
    x = np.concatenate([x, np.ones(t.size), -np.ones(t.size), [0.0, -0.0, 1e-300, -1e-300],
                        [1.0, 1.0, -1.0, -1.0]])
    got, ref = _atan2_all(y, x), np.arctan2(y, x)
    ulp = np.abs(got - ref) / np.spacing(np.abs(ref))
    assert ulp.max() <= 2.0
    # Signed zeros and the branch cut as libm has them (+-0, +-pi).
    np.testing.assert_array_equal(np.signbit(got), np.signbit(ref))


def test_cos_sin_is_within_rounding_of_libm_on_joint_angles() -> None:
    rng = np.random.default_rng(6)
    k = np.arange(-40, 41) * (np.pi / 4)
    x = np.concatenate([
        rng.uniform(-20.0, 20.0, 1_000_000),
        k, k + 1e-9, k - 1e-9, np.nextafter(k, 100.0),
        rng.uniform(-1e-8, 1e-8, 1000),
    ])
    c, s = _cos_sin_all(x)
    assert np.max(np.abs(c - np.cos(x))) <= 1.2e-16
    assert np.max(np.abs(s - np.sin(x))) <= 1.2e-16


def _poses(robot: hiika.Robot) -> np.ndarray:
    rng = np.random.default_rng(41)
    groups = [rng.uniform(robot.q_min, robot.q_max, size=(3000, 6))]
    groups += list(near_singular(robot, 100, 41).values())
    return hiika.forward_kinematics(robot, np.concatenate(groups))


@pytest.mark.parametrize("seeded", [False, True])
def test_generic_pass_agrees_with_the_general_path_and_leaves_it_every_special_pose(
    robot: hiika.Robot, seeded: bool
) -> None:
    T = _poses(robot)
    seed = None
    if seeded:
        seed = np.random.default_rng(7).uniform(robot.q_min, robot.q_max, (T.shape[0], 6))
    fast, special = solve_analytic_generic(robot, T, seed=seed, singular_tol=1e-7)
    general = solve_analytic(robot, targets(robot, T), seed=seed, singular_tol=1e-7)
    gen = ~special
    # Most random poses are generic; the near-singular draws mostly are not.
    assert gen[:3000].mean() > 0.99
    assert gen[3000:].mean() < 0.5
    # Every pose the general path flags as singular or cannot fill is special.
    assert not (gen & (general.singular != 0).any(axis=1)).any()
    assert general.exists[gen].all()
    # On generic poses: the same 8 branches, in the same slots, exact, the same limit flags.
    np.testing.assert_array_equal(fast.within_limits[gen], general.within_limits[gen])
    assert (fast.position_error[gen] <= POSITION_TOL).all()
    assert (fast.orientation_error[gen] <= ORIENTATION_TOL).all()
    # The same branch: both are exact to rounding, but near (not at) a singular set the pose
    # fixes the joints only to rounding / sigma_min of the Jacobian (down to ~1e-9 here), so the
    # two computations may differ by more than rounding in joint space (seen: 2.6e-7 rad).
    d = np.abs(wrapped(fast.q[gen] - general.q[gen]))
    assert d.max() < 1e-6
    # And through the public entry point, generic and special poses together.
    res = hiika.solve_ik(robot, T, method="analytic", seed=seed)
    np.testing.assert_array_equal(res.exists, general.exists)
    np.testing.assert_array_equal(res.singular, general.singular)
    assert res.reason == general.reason
    assert math.isclose(np.nanmax(np.abs(wrapped(res.q - general.q))), d.max())


def test_compiled_falls_back_to_no_cache_where_numba_has_no_cache_location(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import numba

    real = numba.njit
    calls = []

    def njit(*args: object, cache: bool = False, **kw: object) -> object:
        calls.append(cache)
        if cache:  # what numba raises when no cache directory is writable
            raise RuntimeError("cannot cache function 'f': no locator available for file 'x'")
        return real(*args, cache=cache, **kw)

    monkeypatch.setattr(numba, "njit", njit)

    @kernels.compiled()
    def twice(x: float) -> float:
        return 2.0 * x

    assert twice(1.5) == 3.0
    assert calls == [True, False]
