"""Kinematics of the robot limb from a standard DH table: what the grip-state trials command and measure.

Pure numpy: forward kinematics, the geometric Jacobian, damped least-squares IK with
joint limits and straight-line plans, so a move can be planned and checked without a bus.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from suregrip.errors import InputError

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class DHJoint:
    """One revolute joint in standard (distal) DH: T = Rz(theta) Tz(d) Tx(a) Rx(alpha), theta = q + theta_offset."""

    a_mm: float
    alpha_deg: float
    d_mm: float = 0.0
    theta_offset_deg: float = 0.0

    @classmethod
    def of(cls, spec: DHJoint | Mapping | Sequence[float]) -> DHJoint:
        """A DHJoint from itself, a mapping of its fields (a rig file's entry) or (a, alpha[, d[, offset]])."""
        if isinstance(spec, DHJoint):
            return spec
        try:
            if isinstance(spec, Mapping):
                return cls(**{k: float(v) for k, v in spec.items()})
            return cls(*(float(v) for v in spec))
        except (TypeError, ValueError) as exc:
            raise InputError(f"DH joint {spec!r}: {exc} (expected a_mm, alpha_deg, d_mm, theta_offset_deg)") from None


@dataclass(frozen=True)
class IKResult:
    q_deg: np.ndarray           # (n,) joint angles reached
    error_mm: float             # |FK(q) - target|
    iterations: int
    converged: bool             # error_mm <= the tolerance asked for
    at_limit: np.ndarray        # (n,) bool: joint ended on one of its limits


@dataclass(frozen=True)
class LinePlan:
    """Joint angles for a straight Cartesian line, sample by sample, with how well they track it."""

    t_s: np.ndarray             # (m,) sample times from the start of the move
    target_mm: np.ndarray       # (m, 3) points of the line (absolute, chain base frame)
    q_deg: np.ndarray           # (m, n) planned joint angles; row 0 is the start
    reached_mm: np.ndarray      # (m, 3) FK of the planned joints
    error_mm: np.ndarray        # (m,) |reached - target| at the samples
    midpoint_error_mm: np.ndarray   # (m-1,) joints interpolated half-way between samples vs the line there

    @property
    def max_error_mm(self) -> float:
        """Worst Cartesian tracking error of the planned joints, at the samples and between them."""
        mid = float(self.midpoint_error_mm.max()) if len(self.midpoint_error_mm) else 0.0
        return max(float(self.error_mm.max()), mid)

    @property
    def joint_speed_deg_s(self) -> np.ndarray:
        """(n,) largest speed of each joint between consecutive samples."""
        if len(self.t_s) < 2:
            return np.zeros(self.q_deg.shape[1])
        return np.max(np.abs(np.diff(self.q_deg, axis=0)) / np.diff(self.t_s)[:, None], axis=0)


class DHChain:
    """A serial chain of revolute joints; joint angles in degrees, positions in mm.

    `limits_deg` is (n, 2) [lo, hi] (None: unlimited). `base_rotation` is the 3×3 rotation from the
    chain's base frame (DH frame 0) to the world frame of docs/contracts.md §3, so positions and moves are in
    world axes; the origin stays at the base.
    """

    def __init__(self, joints: Sequence[DHJoint | Mapping | Sequence[float]],
                 limits_deg: Sequence[Sequence[float]] | np.ndarray | None = None,
                 base_rotation: Sequence[Sequence[float]] | np.ndarray | None = None) -> None:
        self.joints = tuple(DHJoint.of(j) for j in joints)
        if not self.joints:
            raise InputError("a DH chain needs at least one joint")
        n = len(self.joints)
        self._a = np.array([j.a_mm for j in self.joints], float)
        self._alpha = np.array([j.alpha_deg for j in self.joints], float) * _DEG
        self._d = np.array([j.d_mm for j in self.joints], float)
        self._offset = np.array([j.theta_offset_deg for j in self.joints], float) * _DEG
        if limits_deg is None:
            limits = np.tile([-np.inf, np.inf], (n, 1))
        else:
            limits = np.asarray(limits_deg, float)
            if limits.shape != (n, 2):
                raise InputError(f"limits_deg must be {n} pairs [lo, hi], one per joint; got shape {limits.shape}")
            if np.any(limits[:, 0] >= limits[:, 1]):
                bad = int(np.argmax(limits[:, 0] >= limits[:, 1])) + 1
                raise InputError(f"limits_deg of joint {bad}: lo {limits[bad - 1, 0]} must be below hi "
                                 f"{limits[bad - 1, 1]}")
        self.limits_deg = limits
        self.base = np.eye(4)
        if base_rotation is not None:
            r = np.asarray(base_rotation, float)
            if r.shape != (3, 3) or not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
                raise InputError("base_rotation must be a 3×3 rotation matrix (orthonormal, determinant +1)")
            self.base[:3, :3] = r

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def reach_mm(self) -> float:
        """Sum of the link lengths: an upper bound on how far the tool gets from the base; scales λ."""
        return float(np.sum(np.hypot(self._a, self._d)))

    # -- forward kinematics (vectorised over any leading axes of q_deg)
    def check_q(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """q_deg as a float array whose last axis is one angle per joint (InputError otherwise)."""
        q = np.asarray(q_deg, float)
        if q.shape[-1:] != (self.n,):
            raise InputError(f"expected {self.n} joint angles, got shape {q.shape}")
        return q

    def link_transforms(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """(..., n, 4, 4): each joint's DH transform from frame i-1 to frame i."""
        theta = self.check_q(q_deg) * _DEG + self._offset
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = np.cos(self._alpha), np.sin(self._alpha)
        a = np.zeros(theta.shape + (4, 4))
        a[..., 0, 0], a[..., 0, 1], a[..., 0, 2], a[..., 0, 3] = ct, -st * ca, st * sa, self._a * ct
        a[..., 1, 0], a[..., 1, 1], a[..., 1, 2], a[..., 1, 3] = st, ct * ca, -ct * sa, self._a * st
        a[..., 2, 1], a[..., 2, 2], a[..., 2, 3] = sa, ca, self._d
        a[..., 3, 3] = 1.0
        return a

    def frames(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """(..., n+1, 4, 4): world-aligned base → frame i for i = 0..n (frame 0 is the base, frame n the tool)."""
        links = self.link_transforms(q_deg)
        t = np.broadcast_to(self.base, links.shape[:-3] + (4, 4))
        out = [t]
        for i in range(self.n):                 # a product along the chain: n is 3-6, the batch is vectorised
            t = t @ links[..., i, :, :]
            out.append(t)
        return np.stack(out, axis=-3)

    def fk(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """(..., 4, 4) base → tool."""
        return self.frames(q_deg)[..., -1, :, :]

    def position_mm(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """(..., 3) tool position."""
        return self.fk(q_deg)[..., :3, 3]

    def jacobian(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """(..., 6, n) geometric Jacobian: rows 0-2 tool linear velocity in mm/rad, rows 3-5 angular in rad/rad.

        Analytic (column i = [z_{i-1} × (p_tool − p_{i-1}); z_{i-1}] for revolute joints) rather than finite
        differences: exact, one FK pass instead of n+1, and no step size to trade truncation against
        round-off. The tests check it against central differences.
        """
        f = self.frames(q_deg)
        z = f[..., :-1, :3, 2]                  # (..., n, 3) joint axes
        p = f[..., :-1, :3, 3]                  # (..., n, 3) joint origins
        tip = f[..., -1:, :3, 3]
        linear = np.cross(z, tip - p)
        return np.concatenate([np.swapaxes(linear, -1, -2), np.swapaxes(z, -1, -2)], axis=-2)

    def position_jacobian(self, q_deg: np.ndarray | Sequence[float]) -> np.ndarray:
        """(..., 3, n) d(position_mm)/d(q) in mm per radian."""
        return self.jacobian(q_deg)[..., :3, :]

    def within_limits(self, q_deg: np.ndarray | Sequence[float], slack_deg: float = 0.0) -> np.ndarray:
        q = self.check_q(q_deg)
        return (q >= self.limits_deg[:, 0] - slack_deg) & (q <= self.limits_deg[:, 1] + slack_deg)


# ---------------------------------------------------------------------------------------------- inverse kinematics

def damping_mm(chain: DHChain, damping: float) -> float:
    """λ of the DLS step in mm/rad: the rig's dimensionless `damping` times the chain's reach.

    Scaling by the reach makes one number fit limbs of any size: singular values of the position
    Jacobian below about λ are damped, those well above it are solved almost exactly.
    """
    if damping < 0:
        raise InputError(f"damping must be >= 0, got {damping}")
    return damping * chain.reach_mm


def dls_step(chain: DHChain, q_deg: np.ndarray, target_mm: np.ndarray, damping: float = 0.05,
             max_step_mm: float | None = None) -> np.ndarray:
    """One damped least-squares step towards a position, clamped to the joint limits: the new q_deg.

    Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, which is the minimum-norm step when the chain is redundant (n > 3) and
    stays bounded (|Δq| ≤ |e| / 2λ) at a singularity. A joint whose step would cross a limit is set on
    the limit and taken out; the others are solved again for the rest of the error (clamping loop),
    so a limit costs accuracy only where no other joint can make up for it.
    """
    q = np.asarray(q_deg, float).copy()
    jac = chain.position_jacobian(q)
    e = np.asarray(target_mm, float) - chain.position_mm(q)
    if max_step_mm is not None:
        norm = float(np.linalg.norm(e))
        if norm > max_step_mm:
            e = e * (max_step_mm / norm)        # linearisation holds only for small steps
    lam2 = damping_mm(chain, damping) ** 2
    lo, hi = chain.limits_deg[:, 0], chain.limits_deg[:, 1]
    dq = np.zeros(chain.n)                      # degrees
    free = np.ones(chain.n, bool)
    rest = e.copy()
    for _ in range(chain.n):
        jf = jac[:, free]
        if lam2 > 0:
            step = np.rad2deg(jf.T @ np.linalg.solve(jf @ jf.T + lam2 * np.eye(3), rest))
        else:                                   # undamped: the pseudo-inverse (Gauss-Newton), for comparison
            step = np.rad2deg(np.linalg.pinv(jf) @ rest)
        trial = q[free] + step
        over = (trial < lo[free]) | (trial > hi[free])
        if not over.any():
            dq[free] = step
            break
        idx = np.flatnonzero(free)[over]
        dq[idx] = np.clip(trial[over], lo[idx], hi[idx]) - q[idx]
        rest = rest - jac[:, idx] @ np.deg2rad(dq[idx])
        free[idx] = False
        if not free.any():
            break
    return np.clip(q + dq, lo, hi)


def solve_position(chain: DHChain, target_mm: np.ndarray | Sequence[float], q0_deg: np.ndarray | Sequence[float],
                   damping: float = 0.05, tol_mm: float = 1e-3, max_iter: int = 200,
                   max_step_mm: float | None = None) -> IKResult:
    """Iterate DLS steps from q0_deg until the tool is within tol_mm of target_mm (position only).

    Starting from the current joints keeps the solution on the same branch (elbow up stays up). An
    unreachable target (outside the workspace or behind a limit) ends at the closest point DLS finds,
    with converged False and the remaining error: the caller decides what that means.
    """
    target = np.asarray(target_mm, float)
    q = np.clip(chain.check_q(q0_deg), chain.limits_deg[:, 0], chain.limits_deg[:, 1])
    step_mm = 0.2 * chain.reach_mm if max_step_mm is None else max_step_mm
    err = float(np.linalg.norm(target - chain.position_mm(q)))
    it = 0
    while err > tol_mm and it < max_iter:
        q_new = dls_step(chain, q, target, damping, step_mm)
        err_new = float(np.linalg.norm(target - chain.position_mm(q_new)))
        it += 1
        if err_new >= err - 1e-12:
            break                               # no closer: a limit or the edge of the workspace
        q, err = q_new, err_new
    lo, hi = chain.limits_deg[:, 0], chain.limits_deg[:, 1]
    at_limit = np.isclose(q, lo, atol=1e-9) | np.isclose(q, hi, atol=1e-9)
    return IKResult(q, err, it, err <= tol_mm, at_limit)


def line_times(duration_s: float, rate_hz: float) -> np.ndarray:
    """Sample times 0, 1/rate, ... up to duration_s, ending exactly on duration_s."""
    if duration_s <= 0 or rate_hz <= 0:
        raise InputError(f"duration_s and rate_hz must be positive (got {duration_s}, {rate_hz})")
    t = np.arange(int(np.floor(duration_s * rate_hz + 1e-9)) + 1) / rate_hz
    if t[-1] < duration_s - 1e-9:
        t = np.append(t, duration_s)
    return t


def plan_line(chain: DHChain, q0_deg: np.ndarray | Sequence[float], move_mm: np.ndarray | Sequence[float],
              duration_s: float, rate_hz: float, damping: float = 0.05, tol_mm: float = 1e-3,
              max_iter: int = 50) -> LinePlan:
    """Joint angles that carry the tool from FK(q0) along a straight line by move_mm at constant speed.

    Sampled at rate_hz (as the simulated limb is: t = 0 is the start); each sample's IK starts from the
    previous one, so the joints move continuously. Near a singularity or a limit DLS trades accuracy
    for bounded joint motion; `error_mm` and `midpoint_error_mm` say how far the planned joints are from
    the line, so a driver can refuse a move it cannot track.
    """
    q0 = np.clip(chain.check_q(q0_deg), chain.limits_deg[:, 0], chain.limits_deg[:, 1])
    move = np.asarray(move_mm, float).reshape(3)
    t = line_times(duration_s, rate_hz)
    start = chain.position_mm(q0)
    targets = start + np.outer(t / duration_s, move)
    q = np.empty((len(t), chain.n))
    q[0] = q0
    for i in range(1, len(t)):                  # each solve warm-starts from the previous sample
        q[i] = solve_position(chain, targets[i], q[i - 1], damping, tol_mm, max_iter).q_deg
    reached = chain.position_mm(q)
    mid_q = 0.5 * (q[1:] + q[:-1])
    mid_target = 0.5 * (targets[1:] + targets[:-1])
    return LinePlan(t, targets, q, reached, np.linalg.norm(reached - targets, axis=1),
                    np.linalg.norm(chain.position_mm(mid_q) - mid_target, axis=1))
