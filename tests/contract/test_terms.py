"""Contract tests of the Term protocol (ccbf_manip.terms): every kind of term passes one
finite-difference test of its rows, and a user-written Term plugs into DistanceField.

Coal tolerance 1e-10 and central differences with step 1e-5 (see tests/test_field.py for
the error budget: ≤ 3e-9 on polytopes/spheres/capsules, ~√tol on cylinders).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from contract.fd import central_differences

from ccbf_manip import DistanceField, load_robot
from ccbf_manip.scenarios.drones import interdrone_term
from ccbf_manip.scene import Box, Capsule, Scene, Sphere
from ccbf_manip.terms import (
    CallableTerm,
    CollisionPairs,
    JointLimits,
    KinematicState,
    StatefulTerm,
    Term,
    TermRows,
    TermValues,
    as_term,
)
from ccbf_manip.terms.term import StatefulAdapter

STEP = 1e-5


def fd_rows(term, model, q: np.ndarray) -> np.ndarray:
    """Central differences of term.evaluate(...).values along every tangent direction (k × nv)."""
    data = model.createData()
    return central_differences(
        lambda x: term.evaluate(KinematicState.compute(model, data, x)).values.copy(), q, STEP, model
    )


def check_contract(term, model, q: np.ndarray, atol: float) -> None:
    """The record protocol (evaluate → TermValues, gradients → TermRows) against central differences,
    for a Term or, through the adapter, a term of the older protocol."""
    assert isinstance(term, (Term, StatefulTerm))
    adapted = as_term(term)
    assert isinstance(adapted, Term)
    state = KinematicState.compute(model, model.createData(), q)
    rec = adapted.evaluate(state)
    values = rec.values
    assert values.shape == (len(term.labels),)
    idx = np.arange(values.size)
    out = adapted.gradients(state, rec, idx)
    rows = out.rows
    assert rows.shape == (values.size, model.nv)
    assert out.witnesses is None or out.witnesses.shape == (values.size, 2, 3)
    assert out.dF_dt is None or out.dF_dt.shape == (values.size,)
    if term.geometric:
        assert rec.distances is not None and rec.distances.shape == values.shape
    fd = fd_rows(adapted, model, q)
    np.testing.assert_allclose(rows, fd, atol=atol, rtol=0)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def test_collision_pairs_rows_match_finite_differences(panda):
    scene = Scene(
        [
            Sphere("ball", radius=0.08, pose=[0.45, 0.25, 0.45]),
            Box("crate", size=(0.2, 0.3, 0.2), pose=[0.5, -0.3, 0.3]),
            Capsule("bar", radius=0.03, length=0.4, pose=[0.3, 0.0, 0.8]),
        ]
    )
    term = CollisionPairs(panda, scene, self_collision=True, tolerance=1e-10)
    assert len(term.labels) > 27  # 9 geometries × 3 obstacles, plus self pairs
    check_contract(term, panda.model, panda.q0, atol=1e-6)
    # the witness points are on the pair: |p2 - p1| = |d|
    state = KinematicState.compute(panda.model, panda.model.createData(), panda.q0)
    d = term.values(state)
    idx = np.arange(d.size)
    term.rows(state, idx)
    w = term.witnesses(idx)
    dist = term.pair_distances(state)  # Coal's distances (F = d except near a plateau pair's peak)
    np.testing.assert_allclose(np.linalg.norm(w[:, 1] - w[:, 0], axis=1), np.abs(dist), atol=1e-8)


def test_squared_scaled_collision_rows(panda):
    scene = Scene([Sphere("ball", radius=0.1, pose=[0.4, 0.2, 0.5])])
    term = CollisionPairs(panda, scene, squared=True, distance_scale=3.0, tolerance=1e-10)
    check_contract(term, panda.model, panda.q0, atol=1e-6)


def test_joint_limit_rows(panda):
    term = JointLimits(panda.model, gain=[0.5, 1, 2, 3, 4, 5, 6])
    assert len(term.labels) == 14
    check_contract(term, panda.model, panda.q0, atol=1e-7)


def test_callable_term_rows():
    robot = load_robot("drones5")
    term = CallableTerm(interdrone_term(), robot.nv)
    q = robot.q0 + np.random.default_rng(0).normal(0, 0.3, robot.nq)
    check_contract(term, robot.model, q, atol=1e-6)


class HandAbovePlane:
    """A user-written Term: the hand's height above z = 0.2 (one row)."""

    geometric = True
    sparse = False

    def __init__(self, robot, frame: str) -> None:
        self.model = robot.model
        self.frame = robot.model.getFrameId(frame)
        self.labels = [f"{frame} above z=0.2"]
        self._d = np.zeros(1)

    def values(self, state):
        pin.updateFramePlacement(state.model, state.data, self.frame)
        self._d = np.array([state.data.oMf[self.frame].translation[2] - 0.2])
        return self._d

    def rows(self, state, idx):
        J = pin.getFrameJacobian(state.model, state.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
        return J[2:3][idx]

    def distances(self):
        return self._d

    def witnesses(self, idx):
        return np.full((idx.size, 2, 3), np.nan)


def test_a_user_term_is_one_class(panda):
    term = HandAbovePlane(panda, "panda_hand")
    check_contract(term, panda.model, panda.q0, atol=1e-6)
    field = DistanceField(panda, None, terms=[term])
    ev = field.evaluate(panda.q0)
    assert field.labels[-1] == "panda_hand above z=0.2"
    assert ev.values[-1] == pytest.approx(term.distances()[0])
    # geometric user terms count in the reported minimum distance
    assert ev.min_distance <= ev.values[-1] + 1e-15


class HandAbovePlaneRecords:
    """The same row through the record protocol: nothing kept between calls."""

    geometric = True
    sparse = False

    def __init__(self, robot, frame: str) -> None:
        self.frame = robot.model.getFrameId(frame)
        self.labels = [f"{frame} above z=0.2 (records)"]

    def evaluate(self, state, *, bound=np.inf, slack=np.inf):
        pin.updateFramePlacement(state.model, state.data, self.frame)
        d = np.array([state.data.oMf[self.frame].translation[2] - 0.2])
        return TermValues(d, d)

    def gradients(self, state, values, idx, *, exact_below=np.inf):
        J = pin.getFrameJacobian(state.model, state.data, self.frame, pin.LOCAL_WORLD_ALIGNED)
        return TermRows(J[2:3][idx], dF_dt=np.zeros(idx.size))


def test_a_record_term_and_an_older_term_give_the_same_field(panda):
    """A term written for the record protocol and one written for the older protocol (adapted)
    give the same D, ∇D and row; the older one is adapted, the record one used as is."""
    new, old = HandAbovePlaneRecords(panda, "panda_hand"), HandAbovePlane(panda, "panda_hand")
    check_contract(new, panda.model, panda.q0, atol=1e-6)
    assert as_term(new) is new and isinstance(as_term(old), StatefulAdapter)
    a = DistanceField(panda, None, terms=[new])
    b = DistanceField(panda, None, terms=[old])
    for q in (panda.q0, panda.random_configuration(np.random.default_rng(3))):
        ea, eb = a.evaluate(q), b.evaluate(q)
        assert ea.D == eb.D and np.array_equal(ea.gradient, eb.gradient)
        assert ea.min_label == new.labels[0] and ea.min_distance == eb.min_distance
        assert np.isnan(ea.witnesses[-1]).all() and np.isnan(eb.witnesses[-1]).all()


def test_something_that_is_no_term_is_rejected_with_a_clear_error(panda):
    with pytest.raises(TypeError, match="is not a Term: implement evaluate"):
        DistanceField(panda, None, terms=[object()])


def test_pair_records_are_immutable_answers_of_one_call(panda):
    """Two evaluations give two records; gradients of the latest works, of an older one refuses
    (Coal's results of the older query are gone), and the older record itself is unchanged."""
    scene = Scene([Sphere("ball", radius=0.08, pose=[0.45, 0.25, 0.45])])
    term = CollisionPairs(panda, scene, self_collision=True)
    data = panda.model.createData()
    s1 = KinematicState.compute(panda.model, data, panda.q0)
    r1 = term.evaluate(s1)
    v1 = r1.values.copy()
    with pytest.raises(dataclasses.FrozenInstanceError):
        r1.values = v1  # type: ignore[misc]
    q2 = panda.random_configuration(np.random.default_rng(1))
    s2 = KinematicState.compute(panda.model, data, q2)
    r2 = term.evaluate(s2)
    idx = np.arange(len(term.labels))
    out = term.gradients(s2, r2, idx)
    assert out.rows.shape == (idx.size, panda.nv) and out.witnesses.shape == (idx.size, 2, 3)
    with pytest.raises(ValueError, match="latest evaluate"):
        term.gradients(s2, r1, idx)
    assert np.array_equal(r1.values, v1) and r1.culled is None and r1.n_queried == idx.size
