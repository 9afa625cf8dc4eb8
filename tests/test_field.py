r"""Distance field D(q) (paper §IV-A): gradients against finite differences, softmin.

Finite-difference tolerance
---------------------------
Fields are built with ``tolerance=1e-10`` (Coal GJK/EPA) and differentiated with central
differences, steps s = 1e-5 and 2s, along every joint direction.

* Distances are then accurate to ~1e-10 m, so the FD noise is ~1e-10/1e-5 = 1e-5 at
  worst (observed ≤ 3e-9) and the truncation error s²·F'''/6 is ~1e-10.
* For polytopes (convex-hull links, boxes), spheres, capsules and rounded boxes Coal's
  witness points are exact and the analytic rows match FD to ≤ 3e-9 (panda, ur5,
  planar arm, 20 samples each): asserted at ``ATOL_EXACT = 1e-6``.
* A Cylinder is a genuinely curved GJK support: the distance converges to the tolerance
  ε but Coal's witness points (hence the normal in ∇d) only to ~√ε (gradient errors
  3e-6…8e-6 at ε = 1e-10). The field refines them exactly (ccbf_manip/terms/refine.py):
  rows involving a cylinder are asserted at ``ATOL_CURVED = 1e-6`` like the others
  (9 of 47 cases fail at that bound without the refinement).
* Rows where the FD itself is unreliable (a witness feature switches within the step, so
  F is not differentiable there) are detected by comparing the two step sizes:
  ``|FD(s) − FD(2s)|∞ > 1e-5`` ⇒ the row is skipped. At most 10% of rows may be skipped.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from contract.fd import central_differences

from ccbf_manip import DistanceField, softmin
from ccbf_manip.field import REFINE_CUTOFF
from ccbf_manip.scene import Cylinder, Scene, Sphere

TOL = 1e-10
STEP = 1e-5
ATOL_EXACT = 1e-6
ATOL_CURVED = 1e-6
FD_CONSISTENCY = 1e-5

FD_ROBOTS = ["panda", "ur5", "planar_4dof"]


def fd_jacobian(field: DistanceField, q: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of every F_i (m × nv) and of D (nv) along each tangent direction."""

    def values_and_D(x: np.ndarray) -> np.ndarray:
        ev = field(x)
        return np.append(ev.values, ev.D)

    J = central_differences(values_and_D, q, step, field.robot.model)
    return J[:-1], J[-1]


@pytest.mark.parametrize("name", FD_ROBOTS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gradients_match_finite_differences(get_robot, sample_free, name, seed):
    robot = get_robot(name)
    rng = np.random.default_rng(1000 * seed + len(name))
    q, field = sample_free(robot, rng, tolerance=TOL)
    ev = field(q)
    assert ev.jacobian.shape == (field.m, robot.nv)
    assert ev.computed.all()
    j1, g1 = fd_jacobian(field, q, STEP)
    j2, g2 = fd_jacobian(field, q, 2 * STEP)

    reliable = np.abs(j1 - j2).max(axis=1) <= FD_CONSISTENCY
    assert reliable.mean() >= 0.9, f"{(~reliable).sum()} of {field.m} rows have an unreliable FD"
    curved = np.array(["cylinder" in lab for lab in field.labels])
    atol = np.where(curved, ATOL_CURVED, ATOL_EXACT)
    err = np.abs(ev.jacobian - j1).max(axis=1)
    bad = np.flatnonzero(reliable & (err > atol))
    assert bad.size == 0, "rows off their FD: " + "; ".join(
        f"{field.labels[k]}: {err[k]:.2e} > {atol[k]:g}" for k in bad[:10]
    )
    # every kind of term was exercised
    kinds = {"sphere", "box", "cylinder", "capsule"}
    assert all(any(k in lab for lab in field.labels) for k in kinds)
    assert any(" lower" in lab for lab in field.labels)
    assert any("obs_" not in lab and "|" in lab for lab in field.labels), "no self-collision rows"

    # ∇D: skip only if D's own FD is unreliable (some heavy row switches feature).
    if np.abs(g1 - g2).max() <= FD_CONSISTENCY:
        scale = max(1.0, float(np.abs(ev.gradient).max()))
        assert np.abs(ev.gradient - g1).max() <= ATOL_CURVED * scale
        # and the chain rule ∇D = Σ w_i ∇F_i holds exactly for the analytic rows
        np.testing.assert_allclose(ev.gradient, ev.weights @ ev.jacobian, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", FD_ROBOTS)
def test_sparse_jacobian_gives_same_gradient(get_robot, sample_free, name):
    robot = get_robot(name)
    rng = np.random.default_rng(7)
    for _ in range(3):
        q, field = sample_free(robot, rng, tolerance=TOL)
        field.refine_cutoff = REFINE_CUTOFF  # the controller's path with refinement of the dominant rows
        full = field.evaluate(q, full_jacobian=True)
        part = field.evaluate(q, full_jacobian=False)
        # culled pairs (the default) enter at a lower bound: D moves by ≤ h·n_c·e^-cutoff, downwards
        c = part.culled
        assert not full.culled.any()
        assert full.D - 1e-15 <= part.D + field.h * c.sum() * np.exp(-field.cutoff) and part.D <= full.D + 1e-15
        np.testing.assert_array_equal(part.values[~c], full.values[~c])
        assert np.all(part.values[c] <= full.values[c])
        # light cylinder rows (weight < e^-REFINE_CUTOFF of the largest) keep Coal's witnesses in the
        # controller's path (field.REFINE_CUTOFF): their rows differ, ∇D by ≤ 2.4e-7 (measured)
        npairs = len(field.pairs.labels)
        light = np.zeros(field.m, dtype=bool)
        light[:npairs] = field.pairs.refined & (part.values[:npairs] > part.values.min() + REFINE_CUTOFF * field.h)
        scale = np.linalg.norm(full.gradient)
        assert np.linalg.norm(part.gradient - full.gradient) <= (1e-6 if light.any() else 1e-9) * scale
        # skipped rows carry negligible weight and are flagged
        assert np.all(part.weights[~part.computed] < 1e-12)
        np.testing.assert_array_equal(part.jacobian[~part.computed], 0.0)
        same = part.computed & ~light
        np.testing.assert_allclose(part.jacobian[same], full.jacobian[same], atol=1e-14)
        rows = part.computed & light
        np.testing.assert_allclose(
            part.jacobian[rows], full.jacobian[rows], atol=1e-2 * max(1.0, np.abs(full.jacobian).max())
        )


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_field_is_a_function_of_q(get_robot, sample_free, name):
    """Same q ⇒ same F, whatever was evaluated before (Coal functors keep state).

    Regression: non-convex meshes wrapped as coal.Convex made GJK's hill-climbing
    support search depend on the previous query (UR5: 7 mm, gradients off by 0.05).
    """
    robot = get_robot(name)
    rng = np.random.default_rng(3)
    q, field = sample_free(robot, rng)
    first = field(q).values.copy()
    for _ in range(5):
        field(robot.random_configuration(rng))
        np.testing.assert_allclose(field(q).values, first, rtol=0, atol=1e-9)
    # and equal to a fresh field's first evaluation
    fresh = DistanceField(robot, field.scene, self_collision=True)
    np.testing.assert_allclose(fresh(q).values, first, rtol=0, atol=1e-9)


def test_labels_and_min_distance(get_robot, sample_free):
    robot = get_robot("panda")
    q, field = sample_free(robot, np.random.default_rng(11))
    ev = field(q)
    assert len(ev.labels) == field.m == ev.values.size
    npair = len(field.geometry_model.collisionPairs)
    d = ev.values[:npair]
    assert ev.min_distance == pytest.approx(d.min())
    assert ev.min_label == ev.labels[int(np.argmin(d))]
    assert ev.closest == ev.labels[int(np.argmin(ev.values))]


def test_moving_obstacle_is_seen(get_robot):
    robot = get_robot("point_2d")
    scene = Scene([Sphere("ball", 0.2, pose=[1.0, 0.0, 0.0])])
    field = DistanceField(robot, scene, joint_limits=False)
    q = np.zeros(2)
    d0 = field(q).min_distance
    scene.set_pose("ball", [0.5, 0.0, 0.0])
    d1 = field(q).min_distance
    assert d0 == pytest.approx(1.0 - 0.2 - 0.01, abs=1e-6)
    assert d1 == pytest.approx(0.5 - 0.2 - 0.01, abs=1e-6)


def test_only_moved_obstacles_are_updated_and_all_stay_right(get_robot):
    robot = get_robot("point_2d")
    scene = Scene([Sphere("a", 0.2, pose=[1.0, 0.0, 0.0]), Sphere("b", 0.1, pose=[0.0, 2.0, 0.0])])
    field = DistanceField(robot, scene, joint_limits=False)
    q = np.zeros(2)
    field(q)
    scene.set_pose("b", [0.0, 3.0, 0.0])
    scene.set_pose("b", [0.0, 1.5, 0.0])  # two moves between evaluations: the last one counts
    ev = field(q)
    assert ev.values[field.labels.index("point_0 | a")] == pytest.approx(1.0 - 0.2 - 0.01, abs=1e-6)
    assert ev.values[field.labels.index("point_0 | b")] == pytest.approx(1.5 - 0.1 - 0.01, abs=1e-6)
    scene.set_pose("a", [0.4, 0.0, 0.0])
    ev = field(q)
    assert ev.values[field.labels.index("point_0 | a")] == pytest.approx(0.4 - 0.2 - 0.01, abs=1e-6)
    assert ev.values[field.labels.index("point_0 | b")] == pytest.approx(1.5 - 0.1 - 0.01, abs=1e-6)


# ---------------------------------------------------------------------------- softmin


@pytest.mark.parametrize("seed", range(20))
def test_softmin_bounds(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 200))
    h = float(10 ** rng.uniform(-4, 1))
    g = rng.normal(size=m) * 10 ** rng.uniform(-3, 2)
    val, w = softmin(g, h)
    assert g.min() - 1e-12 <= val <= g.min() + h * math.log(m) + 1e-12 * max(1, abs(g.min()))
    assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    # the weights are the gradient of the softmin
    k = int(rng.integers(m))
    eps = 1e-7 * max(h, 1e-3)
    gp, gm = g.copy(), g.copy()
    gp[k] += eps
    gm[k] -= eps
    assert (softmin(gp, h)[0] - softmin(gm, h)[0]) / (2 * eps) == pytest.approx(w[k], abs=1e-5)


def test_softmin_bounds_are_attained():
    """Averaged softmin: equal values give the min; one min and far-away others give min + h ln m."""
    assert softmin(np.full(7, 0.3), 0.05)[0] == pytest.approx(0.3, abs=1e-15)
    g = np.array([0.3] + [1e3] * 6)
    assert softmin(g, 0.05)[0] == pytest.approx(0.3 + 0.05 * math.log(7), abs=1e-12)


@pytest.mark.parametrize("h", [1.0, 1e-2, 1e-6, 1e-12, 1e-300])
def test_softmin_no_overflow_wide_range(h):
    g = np.logspace(-6, 3, 500)
    with np.errstate(over="raise", invalid="raise", divide="raise"):  # underflow to 0 is fine
        val, w = softmin(g, h)
    assert math.isfinite(val) and np.all(np.isfinite(w))
    assert 1e-6 <= val <= 1e-6 + h * math.log(g.size) + 1e-15
    assert w.sum() == pytest.approx(1.0)
    # a naive log-sum-exp would be −h·ln(mean(exp(−g/h))) = ln(0) for small h
    if h <= 1e-9:
        with np.errstate(all="ignore"):
            assert not np.isfinite(-h * np.log(np.mean(np.exp(-g / h))))


def test_softmin_large_values_no_overflow():
    g = np.array([1e3, 1e3 + 1e-6, 2e3])
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        val, _ = softmin(g, 1e-3)
    assert 1e3 <= val <= 1e3 + 1e-3 * math.log(3)


def test_margin_default_and_warning(get_robot):
    robot = get_robot("planar_4dof")
    scene = Scene([Sphere("ball", 0.5, pose=[1.5, 1.3, 0.0])])
    field = DistanceField(robot, scene, smoothing=0.04)
    assert field.margin == pytest.approx(0.04 * math.log(field.m))
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        DistanceField(robot, scene, smoothing=0.04, margin=0.04 * math.log(field.m) + 1e-9)
    with pytest.warns(UserWarning, match="margin"):
        DistanceField(robot, scene, smoothing=0.04, margin=0.01)


def test_default_margin_makes_positive_D_safe(get_robot):
    """With δ = h ln m, D(q) > 0 implies every F_i(q) > 0 (paper §IV-A)."""
    robot = get_robot("planar_4dof")
    scene = Scene([Sphere("ball", 0.5, pose=[1.5, 1.3, 0.0])])
    field = DistanceField(robot, scene, smoothing=0.04)
    rng = np.random.default_rng(0)
    n_pos = 0
    for _ in range(300):
        ev = field(robot.random_configuration(rng))
        assert ev.values.min() <= ev.D + field.margin + 1e-12
        if ev.D > 0:
            n_pos += 1
            assert ev.values.min() > 0
    assert n_pos > 10


def test_bad_arguments(get_robot):
    robot = get_robot("point_2d")
    with pytest.raises(ValueError, match="smoothing"):
        DistanceField(robot, None, smoothing=0.0)
    with pytest.raises(ValueError, match="no terms"):
        DistanceField(robot, None, joint_limits=False)


def test_controller_path_keeps_coal_witnesses_by_default(get_robot):
    """refine_cutoff = −∞ by default: the controller's rows use Coal's witnesses (a cylinder
    row's ∇F within ~√tol, measured ≤ 6e-3 relative) while evaluate(q) refines them exactly."""
    robot = get_robot("panda")
    scene = Scene([Cylinder("post", 0.05, 0.6, pose=[0.45, 0.0, 0.45])])
    field = DistanceField(robot, scene)
    assert field.refine_cutoff == -math.inf
    q = robot.q0
    full, part = field.evaluate(q), field.evaluate(q, full_jacobian=False)
    assert part.D == full.D
    rel = np.linalg.norm(part.gradient - full.gradient) / np.linalg.norm(full.gradient)
    assert 0.0 < rel < 1e-2
    field.refine_cutoff = REFINE_CUTOFF
    part = field.evaluate(q, full_jacobian=False)
    assert np.linalg.norm(part.gradient - full.gradient) / np.linalg.norm(full.gradient) < 1e-6
