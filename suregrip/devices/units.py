"""Force units of the gauges, so every driver hands the runner positive tension in newtons."""

from __future__ import annotations

from suregrip.errors import SureGripError

# newtons per unit; keys lower-case (gauges print "lbF", "kgF", "N", "mN", ...)
NEWTONS_PER_UNIT: dict[str, float] = {
    "n": 1.0,
    "mn": 1e-3,
    "kn": 1e3,
    "lbf": 4.4482216152605,
    "lb": 4.4482216152605,
    "ozf": 0.27801385095378125,
    "oz": 0.27801385095378125,
    "kgf": 9.80665,
    "kg": 9.80665,
    "gf": 0.00980665,
    "g": 0.00980665,
    "klbf": 4448.2216152605,
}


def newtons_per(unit: str) -> float:
    """Conversion factor of a force unit as a gauge or rig file spells it; unknown units are an error."""
    try:
        return NEWTONS_PER_UNIT[unit.strip().lower()]
    except KeyError:
        known = ", ".join(sorted({"N", "mN", "kN", "lbF", "ozF", "kgF", "gF"}))
        raise SureGripError(f"force unit {unit!r} is not known (known: {known})") from None


def tension_N(value: float, unit: str, tension_sign: int = -1) -> float:
    """Tension in newtons from a gauge value; `tension_sign` is the sign the gauge gives tension (-1 on Mark-10)."""
    return float(value) * newtons_per(unit) * (1.0 if tension_sign > 0 else -1.0)
