"""The real robot limb for grip-state trials: Dynamixel X-series joints on one Protocol 2.0 bus.

A straight-line move is planned by damped least-squares IK (gripstate/kinematics.py) and streamed
as one Sync Write of goal positions and one Sync Read of present positions per sample, so a hooked
gripper shows as measured joints lagging their goals.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from suregrip.devices.dynamixel_bus import (
    CONTROL_TABLE,
    DEG_PER_PULSE,
    MODELS,
    PULSES_PER_REV,
    DynamixelBus,
    DynamixelModel,
)
from suregrip.devices.interfaces import DeviceError, LimbSample
from suregrip.errors import InputError
from suregrip.gripstate.kinematics import DHChain, DHJoint, plan_line

MODE_POSITION, MODE_EXTENDED_POSITION = 3, 4
#: the range of Goal Position in extended position mode (±256 turns), e-manual
EXTENDED_RANGE = (-1_048_575, 1_048_575)
_RPM_UNIT = 0.229                       # Velocity Limit (44) unit
_GOAL = CONTROL_TABLE["goal_position"]
_PRESENT = CONTROL_TABLE["present_position"]
_ONE_ID = re.compile(r"^dynamixel id (\d+)$")


class DynamixelLimb:
    """A limb of n Dynamixel joints (ids on one bus) with standard-DH kinematics; plays the Limb role.

    Joint angle k (degrees, the DH q) = direction[k] × (pulses − zero_position[k]) × 360/4096.
    Connecting pings every id (unknown model: DeviceError), and sets position mode (3, or extended
    position mode 4 when the limits need more than the single-turn 0..4095 range) with the Min / Max
    Position Limits (52 / 48) from limits_deg, then torque on. Torque goes off only when those EEPROM
    items must change: a limb already set up is never dropped. A joint outside its limits is a fault.

    Odometry here is encoder odometry: the FK of the measured joints. When the rig asks for camera
    odometry, the hand-eye visual odometry replaces it (the encoders cannot see a slipping gripper
    that the joints still follow). `odometry_var_mm2` is the variance per axis of that position; None
    derives it sample by sample from the encoders' quantisation (1 pulse, variance 1/12 pulse²)
    through the position Jacobian.

    `damping` is the dimensionless DLS damping (λ = damping × reach). `settle_s` keeps sampling,
    the goal held at the end of the line, for that long after the move. `plan_tolerance_mm`: a
    planned line whose joints miss it by more than this (workspace edge, joint limit, singularity)
    is refused before anything moves. `base_rotation` turns the DH base frame into world axes
    (docs/contracts.md §3), in which moves are given. `bus` shares one DynamixelBus with other drivers of the
    same thread (the gripper); such a bus is not closed by `close()`.
    """

    def __init__(self, port: str, baudrate: int = 57600, ids: Sequence[int] = (2, 3, 4),
                 dh: Sequence[DHJoint | Mapping | Sequence[float]] = (), zero_position: Sequence[int] = (),
                 direction: Sequence[int] = (), limits_deg: Sequence[Sequence[float]] = (),
                 damping: float = 0.05, odometry_var_mm2: float | None = None, settle_s: float = 0.0,
                 reply_timeout_s: float = 0.1, base_rotation: Sequence[Sequence[float]] | None = None,
                 plan_tolerance_mm: float = 0.5, *, bus: DynamixelBus | None = None) -> None:
        self.port = port
        self.ids = [int(i) for i in ids]
        self.device = f"limb (dynamixel ids {','.join(map(str, self.ids))})"
        n = len(self.ids)
        for name, value in (("dh", dh), ("zero_position", zero_position), ("direction", direction),
                            ("limits_deg", limits_deg)):
            if len(value) != n:
                raise DeviceError(self.device, port, f"{name} has {len(value)} entries but ids has {n}: "
                                                     "give one per joint")
        if len(set(self.ids)) != n:
            raise DeviceError(self.device, port, f"ids {self.ids} repeat an id")
        if any(d not in (-1, 1) for d in direction):
            raise DeviceError(self.device, port, f"direction {list(direction)} must hold only +1 or -1")
        try:
            self.chain = DHChain(dh, limits_deg, base_rotation)
        except InputError as exc:
            raise DeviceError(self.device, port, str(exc)) from None
        self.zero = np.asarray(zero_position, float)
        self.direction = np.asarray(direction, float)
        self.damping, self.odometry_var_mm2, self.settle_s = damping, odometry_var_mm2, settle_s
        self.plan_tolerance_mm = plan_tolerance_mm
        ends = self._pulses(self.chain.limits_deg.T)          # (2, n) pulses at lo and hi
        self.min_pulses = np.floor(ends.min(axis=0)).astype(int)
        self.max_pulses = np.ceil(ends.max(axis=0)).astype(int)
        single_turn = bool(np.all(self.min_pulses >= 0) and np.all(self.max_pulses <= PULSES_PER_REV - 1))
        self.mode = MODE_POSITION if single_turn else MODE_EXTENDED_POSITION
        if not single_turn and (self.min_pulses.min() < EXTENDED_RANGE[0] or self.max_pulses.max() > EXTENDED_RANGE[1]):
            raise DeviceError(self.device, port, "limits_deg reach beyond ±256 turns of extended position mode")
        self.bus = bus if bus is not None else DynamixelBus(port, baudrate, reply_timeout_s)
        self._owns_bus = bus is None
        self.models: dict[int, DynamixelModel] = {}
        self.firmware: dict[int, int] = {}
        self.velocity_limit_deg_s = np.full(n, np.inf)
        self._generation = -1
        self.moves = 0
        self.late_samples = 0                # samples of the last move that started after their time
        try:
            self._connect()
        except BaseException:
            self.close()
            raise

    # -- conversions
    def _pulses(self, q_deg: np.ndarray) -> np.ndarray:
        return self.zero + self.direction * np.asarray(q_deg, float) / DEG_PER_PULSE

    def _angles(self, pulses: np.ndarray) -> np.ndarray:
        return self.direction * (np.asarray(pulses, float) - self.zero) * DEG_PER_PULSE

    def joint_name(self, dxl_id: int) -> str:
        return f"limb joint {self.ids.index(dxl_id) + 1} (dynamixel id {dxl_id})"

    def _fault(self, exc: DeviceError) -> DeviceError:
        """The bus's error, renamed after the joint it concerns."""
        if exc.device.startswith("limb"):
            return exc
        m = _ONE_ID.match(exc.device)
        device = self.joint_name(int(m.group(1))) if m and int(m.group(1)) in self.ids else self.device
        return DeviceError(device, exc.port or self.port, exc.cause)

    # -- set-up
    def _connect(self) -> None:
        try:
            for dxl_id in self.ids:
                number, self.firmware[dxl_id] = self.bus.ping(dxl_id)
                model = MODELS.get(number)
                if model is None:
                    known = ", ".join(f"{m.name} ({k})" for k, m in MODELS.items())
                    raise DeviceError(self.joint_name(dxl_id), self.port,
                                      f"model number {number} is not a supported Dynamixel (known: {known})")
                self.models[dxl_id] = model
            self._configure()
        except DeviceError as exc:
            raise self._fault(exc) from None
        self._generation = self.bus.generation

    def _configure(self) -> None:
        for k, dxl_id in enumerate(self.ids):
            wanted = {"operating_mode": self.mode}
            if self.mode == MODE_POSITION:              # extended mode ignores the position limits
                wanted |= {"min_position_limit": int(self.min_pulses[k]), "max_position_limit": int(self.max_pulses[k])}
            stale = {name: v for name, v in wanted.items() if self.bus.read_item(dxl_id, name) != v}
            if stale:                                   # EEPROM: writable only with torque off
                self.bus.write_item(dxl_id, "torque_enable", 0)
                for name, value in stale.items():
                    self.bus.write_item(dxl_id, name, value)
            if not self.bus.read_item(dxl_id, "torque_enable"):
                self.bus.write_item(dxl_id, "torque_enable", 1)
            limit = self.bus.read_item(dxl_id, "velocity_limit")
            self.velocity_limit_deg_s[k] = limit * _RPM_UNIT * 6.0 if limit else np.inf
        q = self._read_angles()
        outside = ~self.chain.within_limits(q, slack_deg=DEG_PER_PULSE)
        if outside.any():
            k = int(np.argmax(outside))
            lo, hi = self.chain.limits_deg[k]
            raise DeviceError(self.joint_name(self.ids[k]), self.port,
                              f"at {q[k]:.1f}°, outside limits_deg [{lo:g}, {hi:g}]: check zero_position and "
                              "direction, or move the joint inside its limits")

    def _ready(self) -> None:
        """After the port was reopened (cable back, or a fault), ping and set up every joint again."""
        try:
            if self.bus.connect(self.device) == self._generation:
                return
        except DeviceError as exc:
            raise self._fault(exc) from None
        self._connect()

    def _read_pulses(self) -> np.ndarray:
        present = self.bus.sync_read(self.ids, _PRESENT.address, _PRESENT.size, signed=True)
        return np.array([present[i] for i in self.ids], float)

    def _read_angles(self) -> np.ndarray:
        return self._angles(self._read_pulses())

    def _write_goals(self, pulses: np.ndarray) -> None:
        self.bus.sync_write(_GOAL.address, _GOAL.size, {i: int(p) for i, p in zip(self.ids, pulses, strict=True)})

    def _variance_mm2(self, q_deg: np.ndarray) -> float:
        if self.odometry_var_mm2 is not None:
            return float(self.odometry_var_mm2)
        jac = self.chain.position_jacobian(q_deg)       # mm/rad
        var_rad2 = np.deg2rad(DEG_PER_PULSE) ** 2 / 12.0
        return max(float(np.sum(jac**2) * var_rad2 / 3.0), 1e-12)

    # -- Limb role
    def identify(self) -> str:
        self._ready()
        joints = ", ".join(f"id {i} {self.models[i].name} fw {self.firmware[i]}" for i in self.ids)
        try:
            mark = self.bus.peer_mark(self.ids[0])
        except DeviceError as exc:
            raise self._fault(exc) from None
        return (f"Dynamixel limb of {len(self.ids)} joints ({joints}) on {self.port}, operating mode "
                f"{self.mode}{mark}")

    def settings(self) -> dict:
        """The joints' set-up as configured (no I/O) and their present positions (one Sync Read; None if it fails)."""
        try:
            pulses: list[int] | None = [int(p) for p in self._read_pulses()]
        except DeviceError:
            pulses = None
        return {"driver": "dynamixel", "port": self.port, "baudrate": self.bus.baudrate, "ids": list(self.ids),
                "models": {str(i): m.name for i, m in self.models.items()},
                "firmware": {str(i): fw for i, fw in self.firmware.items()}, "operating_mode": self.mode,
                "zero_position": [int(z) for z in self.zero], "direction": [int(d) for d in self.direction],
                "position_pulses": pulses,
                "position_deg": None if pulses is None else [round(float(a), 3) for a in self._angles(pulses)]}

    def joint_pulses(self) -> list[int]:
        """Present Position of each joint in pulses (one Sync Read), the unit of the rig file's zero_position."""
        self._ready()
        try:
            return [int(p) for p in self._read_pulses()]
        except DeviceError as exc:
            raise self._fault(exc) from None

    def joint_angles_deg(self) -> np.ndarray:
        """The measured joint angles (one Sync Read)."""
        self._ready()
        try:
            return self._read_angles()
        except DeviceError as exc:
            raise self._fault(exc) from None

    def pose_mm(self) -> np.ndarray:
        """FK position of the measured joints (world axes, origin at the limb base)."""
        return self.chain.position_mm(self.joint_angles_deg())

    def move_straight(self, move_mm: np.ndarray, duration_s: float, rate_hz: float) -> Iterator[LimbSample]:
        """Move the tool along a straight line by move_mm (world mm) at constant speed, sampling at rate_hz.

        The line is planned from the measured joints before anything moves (DeviceError if it cannot be
        tracked within plan_tolerance_mm, or is faster than a servo's Velocity Limit). Each sample, paced
        on time.monotonic, is one Sync Write of goals and one Sync Read of present positions; it yields
        commanded_mm = FK of the goal pulses sent and odometry_mm = FK of the measured ones, both relative
        to the start, with t_s when the reading came back. After the last sample (and settle_s), a joint
        left more than a degree short of its goal (a hooked gripper holding the limb) gets its goal set
        to where it is, with one more Sync Write, so it does not leap when the hold lets go.
        """
        move = np.asarray(move_mm, float).reshape(3)
        q0 = self.joint_angles_deg()
        plan = plan_line(self.chain, q0, move, duration_s, rate_hz, self.damping)
        self._check_plan(plan, move)
        goals = np.clip(np.rint(self._pulses(plan.q_deg)), self.min_pulses, self.max_pulses)
        commanded = self.chain.position_mm(self._angles(goals))
        start = self.chain.position_mm(q0)
        self.moves += 1
        self.late_samples = 0
        period = 1.0 / rate_hz
        times = list(plan.t_s)
        if self.settle_s > 0:
            extra = np.arange(1, int(np.ceil(self.settle_s * rate_hz)) + 1) * period
            times += list(plan.t_s[-1] + extra)
        t0 = time.monotonic()
        pulses = None
        for i, t_plan in enumerate(times):
            k = min(i, len(goals) - 1)
            wait = t0 + t_plan - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            elif i and wait < -0.5 * period:
                self.late_samples += 1
            try:
                self._write_goals(goals[k])             # held at the end while settling: every sample alike
                pulses = self._read_pulses()
            except DeviceError as exc:
                raise self._fault(exc) from None
            t_s = time.monotonic() - t0
            q = self._angles(pulses)
            yield LimbSample(t_s, commanded[k] - start, self.chain.position_mm(q) - start, self._variance_mm2(q))
        if pulses is not None:
            short = np.abs(pulses - goals[-1]) * DEG_PER_PULSE > 1.0
            if short.any():
                try:
                    self._write_goals(np.where(short, pulses, goals[-1]))
                except DeviceError as exc:
                    raise self._fault(exc) from None

    def _check_plan(self, plan, move: np.ndarray) -> None:
        if plan.max_error_mm > self.plan_tolerance_mm:
            worst = int(np.argmax(plan.error_mm))
            raise DeviceError(self.device, self.port,
                              f"cannot move {move.tolist()} mm in a straight line: the planned joints miss it by "
                              f"{plan.max_error_mm:.2f} mm (> plan_tolerance_mm {self.plan_tolerance_mm}) near "
                              f"t = {plan.t_s[worst]:.2f} s (workspace edge, joint limit or singularity); "
                              "shorten the move or start from another pose")
        fast = plan.joint_speed_deg_s > self.velocity_limit_deg_s
        if fast.any():
            k = int(np.argmax(fast))
            raise DeviceError(self.joint_name(self.ids[k]), self.port,
                              f"the move needs {plan.joint_speed_deg_s[k]:.0f}°/s, above the servo's Velocity Limit "
                              f"(44) of {self.velocity_limit_deg_s[k]:.0f}°/s: lengthen duration_s")

    def close(self) -> None:
        """Close the port (when this limb opened it); torque stays on: the limb may be holding the robot."""
        if self._owns_bus:
            self.bus.close()
