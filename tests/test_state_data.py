"""A KinematicState's Pinocchio Data holds the kinematics at q and nothing a rate-dependent call wrote.

J̇, the link velocities, the RNEA trace and the gravity torques run on the thread's scratch Data, so
the state's own ``data.v``, ``data.a``, ``data.f``, ``data.dJ``, placements and Jacobians are what
``computeJointJacobians`` + ``updateFramePlacements`` left, and every analysis at a used state gives,
to the bit, what it gives at a fresh state of the same q.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import jacserve
from jacserve.analysis import acceleration, statics, velocity
from jacserve.core.conventions import Form
from jacserve.kinematics import jacobian, jacobian_dot
from test_jacobian_dot import MIMIC

from helpers import assert_close, run_threads

MODELS = ("ur5", "kinova", "panda", "mimic")  # kinova: continuous joints (q_pin != q); mimic joints


def load(robot, name):
    return jacserve.load_urdf(MIMIC, name="mimic") if name == "mimic" else robot(name)


def snapshot(data: pin.Data) -> dict[str, np.ndarray]:
    """Every array a rate-dependent Pinocchio call could write, copied."""
    return {
        "v": np.array([m.vector for m in data.v]),
        "a": np.array([m.vector for m in data.a]),
        "f": np.array([f.vector for f in data.f]),
        "oMi": np.array([M.homogeneous for M in data.oMi]),
        "oMf": np.array([M.homogeneous for M in data.oMf]),
        "J": np.array(data.J),
        "dJ": np.array(data.dJ),
    }


def rate_dependent_calls(state, frame: str, rng) -> dict[str, object]:
    """Every analysis that needs joint rates or a wrench, at ``state``: name -> a call of it."""
    n = state.model.n
    qd, qdd = rng.normal(size=n), rng.normal(size=n)
    F = rng.normal(size=6)
    calls = {
        "velocity": lambda: velocity.direct(state, qd, frame, Form.CONVENTIONAL),
        "link velocities": lambda: velocity.link_velocities(state, qd, frame),
        "J̇ in {n}": lambda: jacobian_dot.jacobian_dot(state, frame, qd, "conventional", expressed_in=frame),
        "acceleration": lambda: acceleration.acceleration(state, qd, qdd, frame),
        "statics with gravity": lambda: statics.joint_torques(state, F, frame, gravity=True),
        "rnea": lambda: statics.rnea_torques(state, F, frame),
        "gravity": lambda: statics.gravity_torques(state, (0.3, -1.0, -9.0)),
    }
    for form in ("conventional", "screw", "body"):
        calls[f"J̇ {form}"] = lambda form=form: jacobian_dot.jacobian_dot(state, frame, qd, form)
    return calls


def analyses(state, frame: str, seed: int) -> list[np.ndarray]:
    """The numbers of each analysis at ``state`` (inputs drawn from ``seed``: the same for each state)."""
    rng = np.random.default_rng(seed)
    n = state.model.n
    qd, qdd, F = rng.normal(size=n), rng.normal(size=n), rng.normal(size=6)
    vel = velocity.direct(state, qd, frame, Form.CONVENTIONAL)
    st = statics.joint_torques(state, F, frame, gravity=True)
    return [
        jacobian.jacobian_matrix(state, frame, Form.BODY),
        vel.twist,
        *(np.r_[lv.v, lv.w, lv.v_base, lv.w_base] for lv in vel.links),
        jacobian_dot.jacobian_dot(state, frame, qd, "screw").matrix,
        acceleration.acceleration(state, qd, qdd, frame).acceleration,
        st.tau,
        st.gravity_tau,
        *(np.r_[lf.f, lf.n, lf.tau] for lf in st.links),
        state.pose(frame).p,
    ]


@pytest.mark.parametrize("name", MODELS)
def test_rate_dependent_calls_leave_the_state_data_as_built(robot, rng, name):
    r = load(robot, name)
    frame = r.default_frame
    for q in r.random_configurations(3, rng):
        state = r.state(q)
        before = snapshot(state.data)
        assert not np.any(before["v"]) and not np.any(before["dJ"])  # built at q alone: no joint rates
        for call, run in rate_dependent_calls(state, frame, rng).items():
            run()
            after = snapshot(state.data)
            changed = [key for key in before if not np.array_equal(before[key], after[key])]
            assert not changed, f"{name}: {call} changed the state's Data in {changed}"


@pytest.mark.parametrize("name", MODELS)
def test_analyses_at_a_used_state_equal_those_at_a_fresh_state(robot, rng, name):
    r = load(robot, name)
    frame = r.default_frame
    for k, q in enumerate(r.random_configurations(3, rng)):
        used = r.state(q)
        for run in rate_dependent_calls(used, frame, rng).values():
            run()
        other = r.state(r.random_configurations(1, rng)[0])  # the thread's scratch Data moves elsewhere
        for run in rate_dependent_calls(other, frame, rng).values():
            run()
        got, fresh = analyses(used, frame, k), analyses(r.state(q), frame, k)
        assert len(got) == len(fresh)
        for i, (a, b) in enumerate(zip(got, fresh, strict=True)):
            assert np.array_equal(a, b), f"{name}: analysis {i} differs at a used state"


def test_rate_dependent_calls_on_many_threads_give_each_thread_its_numbers(robot, rng):
    """Each thread's scratch Data is its own: every analysis at one shared state, on 8 threads at once."""
    r = robot("ur5")
    q = r.random_configurations(1, rng)[0]
    state = r.state(q)
    count = 8
    expected = [analyses(r.state(q), r.default_frame, k) for k in range(count)]
    got: dict[int, list] = {}

    def work(k: int) -> None:
        for _ in range(20):
            got[k] = analyses(state, r.default_frame, k)

    run_threads(work, count)
    for k in range(count):
        for a, b in zip(got[k], expected[k], strict=True):
            assert_close(a, b, 0.0, f"thread {k}")


def test_statics_link_wrenches_in_base_axes_follow_q_not_an_earlier_call():
    """The inward trace's base-axes forces are R_0_link f at this q, whatever ran before on the thread."""
    robot = jacserve.load("ur5")
    rng = np.random.default_rng(3)
    wrench = np.array([1.0, -2.0, 3.0, 0.1, 0.2, -0.3])
    for _ in range(3):
        q, other = rng.uniform(-np.pi, np.pi, (2, robot.n))
        robot.velocity(other, rng.normal(size=robot.n))  # the scratch Data now holds `other`
        robot.jacobian_dot(other, rng.normal(size=robot.n))
        result = robot.statics(q, wrench)
        for link in result.links:
            R_0_link = robot.pose(q, link.name).R  # Pinocchio's frame placement at q
            assert np.allclose(link.f_base, R_0_link @ link.f, atol=1e-12), link.name
            assert np.allclose(link.n_base, R_0_link @ link.n, atol=1e-12), link.name
