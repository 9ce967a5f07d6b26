"""DH kinematics of the limb: FK against hand-computed poses, the Jacobian against finite differences, DLS IK
(accuracy, limits, singularities) and straight-line plans."""

from __future__ import annotations

import numpy as np
import pytest

from suregrip.errors import InputError
from suregrip.gripstate.kinematics import (
    DHChain,
    DHJoint,
    damping_mm,
    dls_step,
    line_times,
    plan_line,
    solve_position,
)

PLANAR = [(100.0, 0.0), (80.0, 0.0), (60.0, 0.0)]                 # a_mm, alpha_deg: links in the x-y plane
LEG = [DHJoint(40.0, 90.0), DHJoint(120.0, 0.0), DHJoint(140.0, 0.0)]   # rigs/bench-limb.yaml
LEG_LIMITS = [[-60.0, 60.0], [-20.0, 90.0], [-150.0, -20.0]]
LEG_START = np.array([0.0, 30.0, -90.0])
S3 = np.sqrt(3.0)


@pytest.fixture
def leg() -> DHChain:
    return DHChain(LEG, LEG_LIMITS)


# ---------------------------------------------------------------------------------------------- forward kinematics

@pytest.mark.parametrize(("q_deg", "xy_mm", "heading_deg"), [
    ((0, 0, 0), (240.0, 0.0), 0.0),
    ((90, 0, 0), (0.0, 240.0), 90.0),
    ((90, -90, 0), (140.0, 100.0), 0.0),                                  # 100 up, then 80 + 60 along x
    ((30, 60, -90), (100 * S3 / 2 + 60.0, 50.0 + 80.0), 0.0),            # headings 30°, 90°, 0°
    ((0, 90, 90), (100.0 - 60.0, 80.0), 180.0),
])
def test_fk_planar_three_link_by_hand(q_deg, xy_mm, heading_deg):
    t = DHChain(PLANAR).fk(q_deg)
    np.testing.assert_allclose(t[:3, 3], [*xy_mm, 0.0], atol=1e-9)
    h = np.deg2rad(heading_deg)
    np.testing.assert_allclose(t[:3, :3], [[np.cos(h), -np.sin(h), 0], [np.sin(h), np.cos(h), 0], [0, 0, 1]],
                               atol=1e-12)


def test_fk_spatial_leg_by_hand(leg):
    # alpha 90° on the coxa turns joints 2-3 to axes parallel to the x-y plane: they lift the foot along z
    np.testing.assert_allclose(DHChain(LEG).position_mm([0, 0, 0]), [300, 0, 0], atol=1e-9)
    np.testing.assert_allclose(DHChain(LEG).position_mm([90, 0, 0]), [0, 300, 0], atol=1e-9)
    np.testing.assert_allclose(DHChain(LEG).position_mm([0, 90, 0]), [40, 0, 260], atol=1e-9)
    # the rig's rest pose: femur 30° up, knee 90° down: x = 40 + 120 cos30 + 140 cos60, z = 60 - 140 sin60
    np.testing.assert_allclose(leg.position_mm(LEG_START), [40 + 60 * S3 + 70, 0, 60 - 70 * S3], atol=1e-9)
    # d and theta offset: joint 1 raised 50 mm and turned 90° at q = 0
    chain = DHChain([DHJoint(40, 90, 50, 90), *LEG[1:]])
    np.testing.assert_allclose(chain.position_mm([0, 0, 0]), [0, 300, 50], atol=1e-9)


def test_fk_vectorised_and_base_rotation(leg):
    q = np.random.default_rng(1).uniform(-60, 60, (4, 5, 3))
    batch = leg.position_mm(q)
    assert batch.shape == (4, 5, 3)
    np.testing.assert_allclose(batch[2, 3], leg.position_mm(q[2, 3]))
    r = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])               # base turned 90° about world z
    np.testing.assert_allclose(DHChain(LEG, LEG_LIMITS, r).position_mm(q), batch @ r.T, atol=1e-9)
    with pytest.raises(InputError, match="rotation"):
        DHChain(LEG, base_rotation=np.diag([1, 1, -1.0]))
    with pytest.raises(InputError, match="3 joint angles"):
        leg.position_mm([0, 0])
    with pytest.raises(InputError, match="joint 2"):
        DHChain(LEG, [[-1, 1], [5, 5], [0, 1]])
    assert DHJoint.of({"a_mm": 1, "alpha_deg": 2}) == DHJoint(1, 2) == DHJoint.of([1, 2])


# ---------------------------------------------------------------------------------------------- Jacobian

def test_jacobian_matches_central_differences():
    chain = DHChain([DHJoint(30, 90, 20, 10), DHJoint(110, -30, 5, -20), DHJoint(90, 45, -10, 5),
                     DHJoint(20, -90, 15, 0)])
    h_deg = 1e-5
    for q in np.random.default_rng(7).uniform(-170, 170, (20, 4)):
        jac = chain.jacobian(q)
        for i in range(chain.n):
            dq = np.zeros(4)
            dq[i] = h_deg
            plus, minus = chain.fk(q + dq), chain.fk(q - dq)
            h = np.deg2rad(2 * h_deg)
            np.testing.assert_allclose(jac[:3, i], (plus[:3, 3] - minus[:3, 3]) / h, atol=1e-5)
            omega = (plus[:3, :3] - minus[:3, :3]) / h @ chain.fk(q)[:3, :3].T     # skew(ω) = Ṙ Rᵀ
            np.testing.assert_allclose(jac[3:, i], [omega[2, 1], omega[0, 2], omega[1, 0]], atol=1e-7)


def test_jacobian_vectorised(leg):
    q = np.random.default_rng(2).uniform(-50, 50, (6, 3))
    jac = leg.position_jacobian(q)
    assert jac.shape == (6, 3, 3)
    np.testing.assert_allclose(jac[4], leg.position_jacobian(q[4]))


# ---------------------------------------------------------------------------------------------- inverse kinematics

def test_ik_reaches_targets_within_0_01_mm(leg):
    rng = np.random.default_rng(3)
    lo, hi = np.array(LEG_LIMITS).T
    for _ in range(30):
        q_true = rng.uniform(lo + 5, hi - 5)
        q0 = np.clip(q_true + rng.uniform(-15, 15, 3), lo, hi)
        target = leg.position_mm(q_true)
        result = solve_position(leg, target, q0, damping=0.05, tol_mm=1e-3)
        assert result.converged, result
        assert np.linalg.norm(leg.position_mm(result.q_deg) - target) < 0.01
        assert np.all(leg.within_limits(result.q_deg))


def test_ik_redundant_chain_is_minimum_norm_and_reaches():
    chain = DHChain([DHJoint(40, 90), DHJoint(100, 0), DHJoint(80, 0), DHJoint(60, 0)])
    q0 = np.array([0.0, 20.0, -40.0, -40.0])
    target = chain.position_mm(q0) + [5.0, 10.0, -8.0]
    result = solve_position(chain, target, q0)
    assert result.converged and result.error_mm < 0.01
    # the step is Jᵀ(...)e: in the row space of J, so no joint motion is wasted in the null space
    q1 = dls_step(chain, q0, chain.position_mm(q0) + [0.0, 0.5, 0.0], damping=0.05)
    jac = chain.position_jacobian(q0)
    null = np.linalg.svd(jac)[2][-1]
    assert abs(np.deg2rad(q1 - q0) @ null) < 1e-9


def test_ik_respects_joint_limits_and_uses_the_other_joints(leg):
    chain = DHChain(LEG, [[-30.0, 30.0], *LEG_LIMITS[1:]])
    reach_q = np.array([45.0, 30.0, -90.0])                 # yaw 45° is beyond the 30° limit
    target = chain.position_mm(reach_q)
    result = solve_position(chain, target, LEG_START)
    assert not result.converged
    assert result.q_deg[0] == pytest.approx(30.0) and result.at_limit[0] and not result.at_limit[1:].any()
    assert np.all(chain.within_limits(result.q_deg))
    # best possible with yaw held at 30°: the target's in-plane point, off by r sin 15°
    r = np.hypot(*target[:2])
    assert result.error_mm == pytest.approx(r * np.sin(np.deg2rad(15.0)), abs=0.05)
    # a step never leaves the limits, even when asked to jump far past them
    q = dls_step(chain, LEG_START, chain.position_mm([60.0, 100.0, -10.0]), damping=0.01)
    assert np.all(chain.within_limits(q))


def test_damping_keeps_the_step_finite_at_a_singularity():
    chain = DHChain(PLANAR[:2] + [(60.0, 0.0)])
    stretched = np.array([0.0, 0.0, 1e-6])                  # all links in line: J loses rank
    target = chain.position_mm(stretched) + [-1.0, 0.0, 0.0] + [0.0, 1e-3, 0.0]
    lam = damping_mm(chain, 0.05)
    e = np.linalg.norm(target - chain.position_mm(stretched))
    damped = dls_step(chain, stretched, target, damping=0.05)
    assert np.all(np.isfinite(damped))
    assert np.linalg.norm(np.deg2rad(damped - stretched)) <= e / (2 * lam) + 1e-12     # the DLS bound
    undamped = dls_step(DHChain(PLANAR), stretched, target, damping=0.0)   # Gauss-Newton: a wild jump
    assert np.max(np.abs(undamped - stretched)) > 1000.0
    # a target beyond the reach: DLS settles at the edge, finite, with the distance left as error
    far = solve_position(chain, [300.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert np.all(np.isfinite(far.q_deg)) and far.error_mm == pytest.approx(60.0, abs=1e-6)
    # near-singular, off-axis: a spatial leg nearly stretched
    leg = DHChain(LEG)
    q = np.array([0.0, 0.0, 1e-4])
    step = dls_step(leg, q, leg.position_mm(q) + [-0.5, 0.2, 0.3], damping=0.05)
    assert np.all(np.isfinite(step)) and np.max(np.abs(step - q)) < 30.0


# ---------------------------------------------------------------------------------------------- straight lines

def test_line_times():
    np.testing.assert_allclose(line_times(1.0, 30.0), np.arange(31) / 30.0)
    t = line_times(0.25, 10.0)
    np.testing.assert_allclose(t, [0.0, 0.1, 0.2, 0.25])
    with pytest.raises(InputError):
        line_times(0.0, 30.0)


def test_straight_line_plan_tracks_the_line(leg):
    move = np.array([0.0, 20.0, 0.0])
    plan = plan_line(leg, LEG_START, move, 1.0, 30.0, damping=0.05)
    assert plan.q_deg.shape == (31, 3)
    np.testing.assert_allclose(plan.q_deg[0], LEG_START)
    np.testing.assert_allclose(plan.target_mm[-1] - plan.target_mm[0], move)
    np.testing.assert_allclose(np.diff(plan.target_mm, axis=0), np.tile(move / 30, (30, 1)), atol=1e-12)
    assert plan.error_mm.max() < 1e-3                       # every sample solved to the IK tolerance
    # between samples the servos move (about) linearly in joint space: the chord's sag is O(step²)
    assert plan.midpoint_error_mm.max() < 0.01
    finer = plan_line(leg, LEG_START, move, 1.0, 60.0)
    assert finer.midpoint_error_mm.max() < 0.3 * plan.midpoint_error_mm.max()
    assert plan.max_error_mm == pytest.approx(max(plan.error_mm.max(), plan.midpoint_error_mm.max()))
    # a 20 mm line at a 214 mm radius is mostly hip yaw: about 5.4°/s
    speed = plan.joint_speed_deg_s
    assert speed[0] == pytest.approx(np.rad2deg(20.0 / 213.9), rel=0.05) and np.all(speed[1:] < speed[0])
    assert np.all(leg.within_limits(plan.q_deg))


def test_plan_reports_a_line_it_cannot_follow(leg):
    plan = plan_line(leg, LEG_START, [200.0, 0.0, 0.0], 1.0, 20.0)      # far past the 300 mm reach
    assert np.all(np.isfinite(plan.q_deg)) and np.all(leg.within_limits(plan.q_deg))
    assert plan.max_error_mm > 50.0
    assert plan.error_mm[0] == 0.0
