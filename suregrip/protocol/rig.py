"""The rig file format: which driver plays each role (camera, gauge, servo, limb, operator).

Like a QCoDeS station file: one YAML, validated against a schema that `labrun schema` prints, so an
editor can complete it. `driver: sim` everywhere is the simulated world; real drivers arrive with
their own config blocks (port, baud rate, register map, ...).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from suregrip.protocol.strict import FieldError


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)   # .inf and .nan are typos, never settings


#: baud rates a rig file may name: pyserial's lowest standard rate up to the fastest dynamixel-sdk opens (4 Mbps);
#: 0 (hang up), a negative number or one that overflows the serial driver is a typo, never a setting
MIN_BAUD, MAX_BAUD = 50, 4_000_000


class SimCamera(Strict):
    driver: Literal["sim"]
    distance_mm: float = Field(450.0, ge=150, le=5000, description="Camera to wall, for scenes it places itself.")
    noise: bool = Field(True, description="D435i depth noise, stereo shadows and speckle.")
    hand_eye: bool = Field(False, description="A hand-eye camera on the limb: colour and depth of a textured "
                           "hold wall from the limb's pose (visual odometry in grip-state trials).")
    hand_eye_distance_mm: float = Field(300.0, ge=160, le=1000, description="Hand-eye camera to wall.")


class PlaybackCamera(Strict):
    """Frames from files (.npy, 16-bit .png, .bag, .db3) instead of a live camera."""

    driver: Literal["playback"]
    files: list[str] = Field(min_length=1, description="Played in order, then from the start again.")
    intrinsics: tuple[float, float, float, float] | None = Field(None, description="fx, fy, ppx, ppy if no sidecar.")


class SimGauge(Strict):
    driver: Literal["sim"]
    noise_N: float = Field(0.03, ge=0, description="Reading noise, newtons RMS.")
    scatter: float = Field(0.08, ge=0, le=1, description="Trial-to-trial scatter of peak force (share of mean).")


class SimServo(Strict):
    driver: Literal["sim"]


class SimLimb(Strict):
    driver: Literal["sim"]
    lag_s: float = Field(0.1, ge=0, description="First-order lag of the free limb behind its command.")
    compliance_mm: float = Field(0.3, ge=0, description="How far a hooked gripper lets the limb move.")
    vo_noise_mm: float = Field(0.05, ge=0, description="Visual-odometry position noise per frame.")


# --- real drivers: every field (but `driver`) is a keyword argument of the driver's constructor ---

class RealSenseCamera(Strict):
    """A live Intel RealSense D435i through pyrealsense2."""

    driver: Literal["realsense"]
    serial: str | None = Field(None, description="Serial number of the camera to use; the first one found if absent.")
    width: int = Field(640, ge=16, le=1920)
    height: int = Field(480, ge=16, le=1080)
    fps: int = Field(30, ge=1, le=300)
    color: bool = Field(False, description="Also stream colour, aligned to depth.")
    timeout_ms: int = Field(1000, ge=50, le=60000, description="A frame that has not come by then is a fault.")
    warmup_frames: int = Field(5, ge=0, le=300, description="Frames dropped after start while auto-exposure settles.")


class Mark10Gauge(Strict):
    """Mark-10 Series 5 / 7 force gauge (or M5I / 7i indicator), GCL2 over USB or RS-232."""

    driver: Literal["mark10"]
    port: str = Field(description="Serial port, e.g. /dev/ttyUSB0 or /dev/serial/by-id/...")
    baudrate: int = Field(115200, ge=MIN_BAUD, le=MAX_BAUD,
                          description="The gauge's menu setting (factory 115200; 9600 behind a stand).")
    timeout_s: float = Field(1.0, gt=0, le=30, description="A reply that has not come by then is a fault.")
    stream: bool = Field(True, description="Stream with AOUTn at the nearest rate >= the protocol's; else poll ?C.")
    unit: str | None = Field("N", description="Unit command sent on connect (N, LB, KG, ...); null keeps the gauge's.")
    tension_sign: Literal[-1, 1] = Field(-1, description="Sign the gauge gives tension (Mark-10: negative).")


class ImadaGauge(Strict):
    """IMADA DS2 / DST / DSV (D command) or ZTA / ZTS (XA commands) force gauge."""

    driver: Literal["imada"]
    port: str
    series: Literal["ds2", "dst", "zt"] = Field("dst", description="ds2 / dst / dsv use D; zt uses XAR / XAG.")
    baudrate: int = Field(19200, ge=MIN_BAUD, le=MAX_BAUD, description="RS-232C 19200; DST/DSV over USB 256000 "
                          "with rtscts.")
    rtscts: bool = False
    timeout_s: float = Field(1.0, gt=0, le=30)
    tension_sign: Literal[-1, 1] = Field(-1, description="Sign the gauge gives tension.")
    small_units: bool = Field(False, description="Low-capacity models: the letters K and O mean gF and ozF "
                              "(not kgF and lbF).")


class ModbusGauge(Strict):
    """A load-cell transmitter or weighing indicator over Modbus RTU or TCP (pymodbus)."""

    driver: Literal["modbus"]
    transport: Literal["rtu", "tcp"] = "rtu"
    port: str | None = Field(None, description="RTU: serial port (or a pyserial URL).")
    host: str | None = Field(None, description="TCP: host name or address.")
    tcp_port: int = Field(502, ge=1, le=65535)
    baudrate: int = Field(9600, ge=MIN_BAUD, le=MAX_BAUD, description="RTU: the transmitter's baud rate.")
    parity: Literal["N", "E", "O"] = "N"
    stopbits: Literal[1, 2] = 1
    device_id: int = Field(1, ge=0, le=255)
    address: int = Field(0, ge=0, le=65535, description="First register of the value (0-based, as on the wire).")
    register_kind: Literal["holding", "input"] = "holding"
    data_type: Literal["float32", "int32", "int16"] = "float32"
    word_order: Literal["big", "little"] = Field("big", description="big = high word first (ABCD); little = CDAB.")
    decimals_address: int | None = Field(None, ge=0, le=65535, description="int types: register holding the "
                                         "number of decimal places.")
    scale: float = Field(1.0, description="Multiplies the decoded value (after decimal places).")
    unit: str = Field("N", description="Unit of the scaled value: N, kgF, lbF, ...")
    tension_sign: Literal[-1, 1] = Field(1, description="Sign the transmitter gives tension.")
    tare_address: int | None = Field(None, ge=0, le=65535, description="Register written to tare on zero().")
    tare_value: int = Field(0xAA55, ge=0, le=65535)
    timeout_s: float = Field(1.0, gt=0, le=30)

    @model_validator(mode="after")
    def _link_given(self) -> ModbusGauge:
        if self.transport == "tcp" and not self.host:
            raise FieldError(("host",), "transport tcp needs host: (the transmitter's or gateway's address), "
                                        "and tcp_port: when it is not 502")
        if self.transport == "rtu" and not self.port:
            raise FieldError(("port",), "transport rtu needs port: (the RS-485 adapter, e.g. /dev/ttyUSB0, or a "
                                        "pyserial URL); for Modbus TCP set transport: tcp and host:")
        return self


class DynamixelServo(Strict):
    """A ROBOTIS Dynamixel X-series servo (XL330 / XM430) driving the gripper, Protocol 2.0."""

    driver: Literal["dynamixel"]
    port: str
    baudrate: int = Field(57600, ge=MIN_BAUD, le=MAX_BAUD, description="The servo's Baud Rate setting (factory 57600).")
    id: int = Field(1, ge=0, le=252)
    open_position: int = Field(2048, description="Goal position (pulses, 4096/rev) of the open gripper.")
    close_position: int = Field(3072, description="Goal position past the closed gripper; it stalls on the hold.")
    grip_current_mA: float = Field(300.0, gt=0, description="Goal current while closing (current-based position).")
    grip_detect_mA: float = Field(150.0, gt=0, description="|present current| at or above this means it holds.")
    move_timeout_s: float = Field(3.0, gt=0, le=60)
    reply_timeout_s: float = Field(0.1, gt=0, le=5, description="Least time the servo gets to answer.")


class DHJoint(Strict):
    """One revolute joint in standard DH: T = Rz(theta) Tz(d) Tx(a) Rx(alpha), theta = joint angle + offset."""

    a_mm: float = Field(description="Link length: along x_i from z_(i-1) to z_i, mm.")
    alpha_deg: float = Field(description="Link twist: about x_i from z_(i-1) to z_i, degrees.")
    d_mm: float = Field(0.0, description="Link offset: along z_(i-1), mm.")
    theta_offset_deg: float = Field(0.0, description="Added to the joint angle to give the DH theta, degrees.")


Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


class DynamixelLimb(Strict):
    """A robot limb of Dynamixel X-series joints on one Protocol 2.0 bus, kinematics from a DH table."""

    driver: Literal["dynamixel"]
    port: str = Field(description="Serial port of the bus, e.g. /dev/serial/by-id/usb-ROBOTIS_U2D2_...")
    baudrate: int = Field(57600, ge=MIN_BAUD, le=MAX_BAUD, description="The servos' Baud Rate setting (factory 57600).")
    ids: list[Annotated[int, Field(ge=0, le=252)]] = Field(min_length=1, description="Dynamixel id of each "
                                                           "joint, base to tool.")
    dh: list[DHJoint] = Field(description="Standard DH parameters of each joint, base to tool.")
    zero_position: list[int] = Field(description="Present position (pulses, 4096/rev) of each joint at joint "
                                     "angle 0 of the DH table.")
    direction: list[Literal[-1, 1]] = Field(description="+1 when increasing pulses increase the DH joint angle, "
                                            "-1 when the servo is mounted the other way.")
    limits_deg: list[tuple[float, float]] = Field(description="[lo, hi] joint angle of each joint, degrees; IK "
                                                  "stays inside, and the servos' position limits are set from them.")
    base_rotation: Matrix3 | None = Field(None, description="Rotation from the DH base frame to the world frame "
                                          "(x along the wall, y up, z out of it), in which moves are given; "
                                          "identity if absent.")
    damping: float = Field(0.05, ge=0, le=1, description="Damped least-squares IK: lambda = damping x reach "
                           "(sum of link lengths); larger is steadier near singularities, less exact.")
    odometry_var_mm2: float | None = Field(None, gt=0, description="Variance per axis of the encoder odometry, "
                                           "mm^2; absent: from the encoders' 1-pulse quantisation.")
    settle_s: float = Field(0.0, ge=0, le=10, description="Keep sampling this long after a move, goal held.")
    plan_tolerance_mm: float = Field(0.5, gt=0, description="Refuse a move whose planned joints miss the "
                                     "straight line by more than this.")
    reply_timeout_s: float = Field(0.1, gt=0, le=5, description="Least time a servo gets to answer.")

    @model_validator(mode="after")
    def _one_entry_per_joint(self) -> DynamixelLimb:
        n = len(self.ids)
        if len(set(self.ids)) != n:
            raise FieldError(("ids",), f"ids {self.ids} repeat an id: each joint needs its own")
        for name in ("dh", "zero_position", "direction", "limits_deg"):
            if len(getattr(self, name)) != n:
                raise FieldError((name,), f"{name} has {len(getattr(self, name))} entries but ids has {n}: "
                                          "give one per joint, in the order of ids")
        for k, (lo, hi) in enumerate(self.limits_deg):
            if lo >= hi:
                raise FieldError(("limits_deg", k), f"joint {k + 1}: lo {lo:g} must be below hi {hi:g}")
        return self


class ConsoleOperator(Strict):
    driver: Literal["console"] = "console"


class Pose(Strict):
    position_mm: tuple[float, float, float]
    rotation: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


CameraConfig = Annotated[SimCamera | PlaybackCamera | RealSenseCamera, Field(discriminator="driver")]
GaugeConfig = Annotated[SimGauge | Mark10Gauge | ImadaGauge | ModbusGauge, Field(discriminator="driver")]
ServoConfig = Annotated[SimServo | DynamixelServo, Field(discriminator="driver")]
LimbConfig = Annotated[SimLimb | DynamixelLimb, Field(discriminator="driver")]


class Rig(Strict):
    """A bench: one driver per role; the gripper definition; where the camera sits."""

    name: str = Field(min_length=1)
    description: str | None = None
    gripper: str | None = Field(None, description="Gripper YAML, relative to this file (default: the PSG-10).")
    camera: CameraConfig = SimCamera(driver="sim")
    camera_pose: Pose | None = Field(None, description="Camera-to-world pose; sim scenes place their own.")
    gauge: GaugeConfig = SimGauge(driver="sim")
    servo: ServoConfig = SimServo(driver="sim")
    limb: LimbConfig = SimLimb(driver="sim")
    operator: ConsoleOperator = ConsoleOperator()
    pace_s: float = Field(0.0, ge=0, le=60, description="Simulated rigs: wall-clock seconds each trial takes.")

    @property
    def simulated(self) -> bool:
        """Any role simulated: the rig needs a SimWorld."""
        return any(getattr(self, role).driver == "sim" for role in ("camera", "gauge", "servo", "limb"))

    def used_roles(self, kind: str | None = None, procedure: object = None) -> tuple[str, ...]:
        """The roles a procedure drives (all roles when kind is None): where its data comes from."""
        all_roles = ("camera", "gauge", "servo", "limb")
        roles = ROLES_USED.get(kind, all_roles) if kind else all_roles
        if getattr(procedure, "odometry", None) == "camera":      # grip state seen by the hand-eye camera
            roles = ("camera", *roles)
        return roles

    def simulated_roles(self, kind: str | None = None, procedure: object = None) -> list[str]:
        """The simulated roles a procedure uses (all roles when kind is None): its data is not measured."""
        return [role for role in self.used_roles(kind, procedure) if getattr(self, role).driver == "sim"]


#: which roles each procedure kind drives; a simulated role it does not use leaves its data measured
ROLES_USED: dict[str, tuple[str, ...]] = {
    "pull": ("gauge", "servo"),
    "detect": ("camera",),
    "slope": ("camera",),
    "evaluate": ("camera", "gauge", "servo"),
    "grip_state": ("servo", "limb"),
    "map": ("camera",),
}
