"""The gripper servo: ROBOTIS Dynamixel X-series on Protocol 2.0, through dynamixel-sdk.

`DynamixelServo` closes the gripper in current-based position mode and tells a hold from a miss by
the current it draws.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from suregrip.devices.dynamixel_bus import (
    CONTROL_TABLE,
    DEG_PER_PULSE,
    MODE_CURRENT_BASED_POSITION,
    MODELS,
    DynamixelBus,
    DynamixelModel,
)
from suregrip.devices.interfaces import DeviceError


@dataclass(frozen=True)
class MotionState:
    moving: bool
    current_mA: float
    position: int                   # pulses


class DynamixelServo:
    """The gripper: an X-series servo in current-based position mode, closing until it stalls on the hold.

    Connecting pings the id (unknown model: DeviceError), turns torque off, sets operating mode 5 and
    the goal current from grip_current_mA, and turns torque on. `close_grip()` returns True when the
    current shows a hold, False when the goal was reached without load. `close()` closes the port and
    leaves torque as it is: a passive spine gripper keeps its hold either way, and dropping torque
    while hanging on a wall is not the driver's call.

    `bus` shares one DynamixelBus between several servos (gripper and limb joints on one cable);
    such a bus is not closed by `close()`. `poll_s` is the polling period while moving,
    `in_position_pulses` how close to the goal counts as arrived, `reply_timeout_s` goes to the bus.
    """

    def __init__(self, port: str, baudrate: int = 57600, id: int = 1, open_position: int = 2048,
                 close_position: int = 3072, grip_current_mA: float = 300.0, grip_detect_mA: float = 150.0,
                 move_timeout_s: float = 3.0, *, bus: DynamixelBus | None = None, poll_s: float = 0.01,
                 in_position_pulses: int = 20, reply_timeout_s: float = 0.1) -> None:
        self.port, self.id = port, id
        self.device = f"dynamixel id {id}"
        self.open_position, self.close_position = open_position, close_position
        self.grip_current_mA, self.grip_detect_mA = grip_current_mA, grip_detect_mA
        self.move_timeout_s, self.poll_s, self.in_position_pulses = move_timeout_s, poll_s, in_position_pulses
        if grip_detect_mA >= grip_current_mA:
            raise DeviceError(self.device, port, f"grip_detect_mA ({grip_detect_mA}) must be below grip_current_mA "
                                                 f"({grip_current_mA}): a stalled servo draws the goal current")
        self.bus = bus if bus is not None else DynamixelBus(port, baudrate, reply_timeout_s)
        self._owns_bus = bus is None
        self.model: DynamixelModel | None = None
        self.firmware = 0
        self._generation = -1
        try:
            self._connect()
        except BaseException:
            self.close()
            raise

    # -- set-up
    def _connect(self) -> None:
        number, self.firmware = self.bus.ping(self.id)
        model = MODELS.get(number)
        if model is None:
            known = ", ".join(f"{m.name} ({n})" for n, m in MODELS.items())
            raise DeviceError(self.device, self.port, f"model number {number} is not a supported Dynamixel "
                                                      f"(known: {known})")
        self.model = model
        self._configure()
        self._generation = self.bus.generation

    def _configure(self) -> None:
        goal_current = round(self.grip_current_mA / self._unit_mA)
        limit = self.bus.read_item(self.id, "current_limit")
        if goal_current > limit:
            raise DeviceError(self.device, self.port, f"grip_current_mA {self.grip_current_mA} exceeds the servo's "
                                                      f"Current Limit (38) of {limit * self._unit_mA:.0f} mA")
        self.bus.write_item(self.id, "torque_enable", 0)
        self.bus.write_item(self.id, "operating_mode", MODE_CURRENT_BASED_POSITION)
        self.bus.write_item(self.id, "goal_current", goal_current)
        self.bus.write_item(self.id, "torque_enable", 1)

    def _ready(self) -> None:
        """After the port was reopened, check the servo is still ours and set it up again if it lost power."""
        if self.bus.connect(self.device) == self._generation:
            return
        number, self.firmware = self.bus.ping(self.id)
        if self.model is None or number != self.model.number:
            self._connect()
            return
        mode = self.bus.read_item(self.id, "operating_mode")
        if mode != MODE_CURRENT_BASED_POSITION or not self.bus.read_item(self.id, "torque_enable"):
            self._configure()
        self._generation = self.bus.generation

    @property
    def _unit_mA(self) -> float:
        assert self.model is not None
        return self.model.current_unit_mA

    # -- Servo role
    def identify(self) -> str:
        """`Dynamixel XL330-M288 id 1 fw 38 on PORT`, from ping; a SureGrip peer adds ` (suregrip-peer)`."""
        self._ready()
        assert self.model is not None
        mark = self.bus.peer_mark(self.id)
        return f"Dynamixel {self.model.name} id {self.id} fw {self.firmware} on {self.port}{mark}"

    def settings(self) -> dict:
        """The servo's set-up as configured (no I/O) and its present position (one read; None if it fails)."""
        try:
            position: int | None = self.bus.read_item(self.id, "present_position")
        except DeviceError:
            position = None
        return {"driver": "dynamixel", "port": self.port, "baudrate": self.bus.baudrate, "ids": [self.id],
                "model": self.model.name if self.model else None, "firmware": self.firmware,
                "operating_mode": MODE_CURRENT_BASED_POSITION, "open_position": self.open_position,
                "close_position": self.close_position, "grip_current_mA": self.grip_current_mA,
                "grip_detect_mA": self.grip_detect_mA, "position_pulses": position,
                "position_deg": None if position is None else round(position * DEG_PER_PULSE, 2)}

    def open(self) -> None:
        """Drive to open_position and wait until it stops there (DeviceError after move_timeout_s)."""
        self._goal(self.open_position)
        deadline = time.monotonic() + self.move_timeout_s
        while True:
            state = self._state()
            if self._arrived(state, self.open_position):
                return
            if time.monotonic() > deadline:
                raise self._timeout("open", self.open_position, state, "check for a jam or the position limits")
            time.sleep(self.poll_s)

    def close_grip(self) -> bool:
        """Drive towards close_position; True when it stalls on a hold (current), False when it closed on nothing."""
        self._goal(self.close_position)
        deadline = time.monotonic() + self.move_timeout_s
        high = 0                    # consecutive polls at or above grip_detect_mA: one is an acceleration spike
        while True:
            state = self._state()
            high = high + 1 if abs(state.current_mA) >= self.grip_detect_mA else 0
            if high >= 2:
                return True
            if self._arrived(state, self.close_position):
                return False
            if time.monotonic() > deadline:
                raise self._timeout("close_grip", self.close_position, state,
                                    f"it stopped short with less than grip_detect_mA {self.grip_detect_mA}; "
                                    "check for a jam or raise grip_current_mA")
            time.sleep(self.poll_s)

    def gripped(self) -> bool:
        """Whether it holds now: |present current| at or above grip_detect_mA."""
        return abs(self.current_mA()) >= self.grip_detect_mA

    def position_deg(self) -> float:
        return self.position_pulses() * DEG_PER_PULSE

    def position_pulses(self) -> int:
        """Present Position (132) in pulses, the unit of the rig file's open_position / close_position."""
        self._ready()
        return self.bus.read_item(self.id, "present_position")

    def current_mA(self) -> float:
        self._ready()
        return self.bus.read_item(self.id, "present_current") * self._unit_mA

    def close(self) -> None:
        """Close the port (when this servo opened it); torque stays as it is."""
        if self._owns_bus:
            self.bus.close()

    # -- helpers
    def _goal(self, position: int) -> None:
        self._ready()
        self.bus.write_item(self.id, "goal_position", position)

    def _state(self) -> MotionState:
        """Moving (122) through present position (132) in one read."""
        start = CONTROL_TABLE["moving"].address
        raw = self.bus.read_bytes(self.id, start, CONTROL_TABLE["present_position"].address + 4 - start)

        def field(name: str) -> int:
            item = CONTROL_TABLE[name]
            return int.from_bytes(raw[item.address - start:item.address - start + item.size], "little",
                                  signed=item.signed)

        return MotionState(bool(field("moving")), field("present_current") * self._unit_mA, field("present_position"))

    def _arrived(self, state: MotionState, goal: int) -> bool:
        return not state.moving and abs(state.position - goal) <= self.in_position_pulses

    def _timeout(self, what: str, goal: int, state: MotionState, hint: str) -> DeviceError:
        return DeviceError(self.device, self.port, f"{what} timed out after {self.move_timeout_s} s at "
                                                   f"{state.position} pulses (goal {goal}, moving {state.moving:d}, "
                                                   f"current {state.current_mA:.0f} mA): {hint}")
