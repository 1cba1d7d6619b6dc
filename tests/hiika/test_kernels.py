"""The compiled kernels: their elementary functions against libm, the generic passes of the
closed form and of HIIKA against the general paths."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

import hiika
from hiika import elementary, level2_search
from hiika.closed_form import solve_analytic, solve_analytic_generic
from hiika.hierarchical import solve_hiika, solve_hiika_generic
from hiika.level2 import coefficients
from hiika.targets import targets

from .conftest import PROMISED_ORIENTATION, PROMISED_POSITION, near_singular, wrapped


@njit(cache=False)
def _atan2_all(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.empty(y.shape[0])
    for i in range(y.shape[0]):
        out[i] = elementary.atan2(y[i], x[i])
    return out


@njit(cache=False)
def _cos_sin_all(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, s = np.empty(x.shape[0]), np.empty(x.shape[0])
    for i in range(x.shape[0]):
        c[i], s[i] = elementary.cos_sin(x[i])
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


def _same_branch(fast: np.ndarray, general: np.ndarray) -> np.ndarray:
    """Per pose and slot (n, 8): the general path's slot nearest the compiled one is the same.

    Near (not at) a singular set the pose fixes the joints only to rounding / sigma_min of the
    Jacobian (sigma_min down to 1e-12 at poses near two sets, not flagged), so the two
    computations of one branch can differ by far more than rounding (seen: 1e-5 rad), while
    two branches can be closer than any fixed tolerance: compare by nearest slot.
    """
    d = np.abs(wrapped(fast[:, :, None, :] - general[:, None, :, :])).max(axis=-1)  # (n, 8, 8)
    return np.argmin(d, axis=2) == np.arange(8)


@pytest.mark.parametrize("method", ["analytic", "hiika"])
@pytest.mark.parametrize("seeded", [False, True])
def test_generic_pass_agrees_with_the_general_path_and_leaves_it_every_special_pose(
    robot: hiika.Robot, method: str, seeded: bool
) -> None:
    T = _poses(robot)
    seed = None
    if seeded:
        seed = np.random.default_rng(7).uniform(robot.q_min, robot.q_max, (T.shape[0], 6))
    if method == "analytic":
        fast, special = solve_analytic_generic(robot, T, seed=seed, singular_tol=1e-7)
        general = solve_analytic(robot, targets(robot, T), seed=seed, singular_tol=1e-7)
    else:
        fast, special = solve_hiika_generic(robot, T, seed=seed, singular_tol=1e-7)
        general = solve_hiika(robot, targets(robot, T), seed=seed, singular_tol=1e-7)
    gen = ~special
    # Most random poses are generic; the near-singular draws mostly are not.
    assert gen[:3000].mean() > 0.99
    assert gen[3000:].mean() < 0.6
    # Every pose the general path flags as singular or cannot fill is special.
    assert not (gen & (general.singular != 0).any(axis=1)).any()
    assert general.exists[gen].all()
    # On generic poses: the same 8 branches, in the same slots, exact, the same limit flags.
    assert _same_branch(fast.q[gen], general.q[gen]).all()
    np.testing.assert_array_equal(fast.within_limits[gen], general.within_limits[gen])
    assert (fast.position_error[gen] <= PROMISED_POSITION).all()
    assert (fast.orientation_error[gen] <= PROMISED_ORIENTATION).all()
    # And through the public entry point, generic and special poses together.
    res = hiika.solve_ik(robot, T, method=method, seed=seed)
    np.testing.assert_array_equal(res.exists, general.exists)
    np.testing.assert_array_equal(res.singular, general.singular)
    np.testing.assert_array_equal(res.reason, general.reason)
    np.testing.assert_array_equal(res.q[special], general.q[special])
    assert res.q1_estimates.shape == general.q1_estimates.shape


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

    @elementary.compiled()
    def twice(x: float) -> float:
        return 2.0 * x

    assert twice(1.5) == 3.0
    assert calls == [True, False]


def test_warm_up_compiles_every_kernel_that_solving_uses(robot: hiika.Robot) -> None:
    # After warm_up, no solve (generic or special poses, any method, with or without a seed)
    # may compile a kernel again: a compile in a request would cost seconds.
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    modules = [importlib.import_module(f"hiika.{m.name}")
               for m in pkgutil.iter_modules(hiika.__path__)]

    def signatures() -> dict[str, int]:
        return {
            f"{mod.__name__}.{name}": len(f.signatures)
            for mod in modules
            for name, f in vars(mod).items()
            if isinstance(f, CPUDispatcher) and not f.targetoptions.get("forceinline")
            and f.__module__ == mod.__name__
        }

    hiika.warm_up(robot)
    before = signatures()
    assert before and all(before.values()), before
    Q = np.concatenate(list(near_singular(robot, 5, 3).values()))
    T = hiika.forward_kinematics(robot, Q)
    for method in ("hiika", "analytic", "paper"):
        rows = slice(0, 2) if method == "paper" else slice(None)
        hiika.solve_ik(robot, T[rows], method=method)
        hiika.solve_ik(robot, T[rows], method=method, seed=Q[rows])
        hiika.solve_ik(robot, T[0], method=method, seed=Q[0])
    hiika.solve_ik(robot, np.asarray(T[:4], order="F"))  # a strided input is made contiguous
    assert signatures() == before


def test_level_one_estimates_lie_near_an_in_limit_root(robot: hiika.Robot) -> None:
    # The constrained reaching (Sec. IV.A) estimates q1 within a few degrees of a solution that
    # respects the limits (measured: median 2.2 deg; the research notes report 8.3 deg for the
    # paper's version), from both starts; and a seed's q1 comes first.
    rng = np.random.default_rng(11)
    q = rng.uniform(robot.q_min, robot.q_max, (1000, 6))
    res = hiika.solve_ik(robot, hiika.forward_kinematics(robot, q))
    assert res.q1_estimates.shape == (1000, 2)
    err = []
    for i in range(1000):
        sol = res.q[i][res.exists[i] & res.within_limits[i], 0]
        err.append(np.abs(wrapped(res.q1_estimates[i][:, None] - sol[None, :])).min())
    assert np.degrees(np.median(err)) < 5.0
    seeded = hiika.solve_ik(robot, hiika.forward_kinematics(robot, q[:5]), seed=q[:5])
    np.testing.assert_array_equal(seeded.q1_estimates[:, 0], q[:5, 0])


def test_a_pose_with_more_roots_than_the_first_capacity_is_searched_again(
    robot: hiika.Robot, monkeypatch: pytest.MonkeyPatch
) -> None:
    T = _poses(robot)[:400]
    cf = coefficients(robot, targets(robot, T))
    anchor = np.zeros(T.shape[0])
    ref = level2_search.find_roots_fast(cf.M, cf.d5, anchor, 24)
    monkeypatch.setattr(level2_search, "MAX_ROOTS", 2)  # every pose with 3 or more roots overflows
    again = level2_search.find_roots_fast(cf.M, cf.d5, anchor, 24)
    assert np.bincount(ref[0]).max() > 2
    order_ref, order_again = np.lexsort((ref[1], ref[0])), np.lexsort((again[1], again[0]))
    for a, b in zip(ref, again, strict=True):
        np.testing.assert_array_equal(a[order_ref], b[order_again])
