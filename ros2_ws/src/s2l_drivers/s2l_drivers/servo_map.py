"""The servo map: servo name -> Maestro channel, pulse limits and angle range (ROS-free)."""
from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass

import yaml

from s2l_common.paths import package_file

SERVO_NAMES = ("shake", "bend_left", "bend_right", "gripper")


class ServoMapError(ValueError):
    """The servo map file is missing, malformed, or inconsistent; the message says where."""


@dataclass(frozen=True)
class Servo:
    name: str
    channel: int
    min_us: float
    max_us: float
    min_angle: float
    max_angle: float
    neutral_us: float
    speed: int = 0
    accel: int = 0

    def angle_to_us(self, angle: float) -> tuple[float, bool]:
        """Pulse width for `angle` [rad], clamped to the limits; returns (us, was_clamped)."""
        if not math.isfinite(angle):
            return self.neutral_us, True
        frac = (angle - self.min_angle) / (self.max_angle - self.min_angle)
        us = self.min_us + frac * (self.max_us - self.min_us)
        clamped = min(max(us, self.min_us), self.max_us)
        return clamped, abs(clamped - us) > 1e-9

    def quarter_us(self, angle: float) -> int:
        """The Set Target value [0.25 us] for ``angle`` [rad], clamped to the limits."""
        return int(round(self.angle_to_us(angle)[0] * 4))

    def us_to_angle(self, us: float) -> float:
        frac = (us - self.min_us) / (self.max_us - self.min_us)
        return self.min_angle + frac * (self.max_angle - self.min_angle)


def default_servo_map_path() -> pathlib.Path:
    """config/servo_map.yaml from the installed share dir, or the source tree."""
    return package_file("s2l_drivers", "config/servo_map.yaml", pathlib.Path(__file__).resolve().parents[1])


def load_servo_map(path=None) -> dict[str, Servo]:
    path = pathlib.Path(path) if path else default_servo_map_path()
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ServoMapError(f"servo map {path} not found; pass servo_map:=/path/to/servo_map.yaml") from None
    except yaml.YAMLError as exc:
        raise ServoMapError(f"servo map {path} is not valid YAML: {exc}") from None
    servos_doc = (doc or {}).get("servos")
    if not isinstance(servos_doc, dict):
        raise ServoMapError(f"servo map {path} needs a top-level 'servos:' mapping")
    servos = {}
    fields = ("channel", "min_us", "max_us", "min_angle", "max_angle", "neutral_us")
    for name, spec in servos_doc.items():
        missing = [f for f in fields if f not in (spec or {})]
        if missing:
            raise ServoMapError(f"servo map {path}: servo '{name}' lacks {', '.join(missing)}")
        servo = Servo(name=name, channel=int(spec["channel"]), min_us=float(spec["min_us"]),
                      max_us=float(spec["max_us"]), min_angle=float(spec["min_angle"]),
                      max_angle=float(spec["max_angle"]), neutral_us=float(spec["neutral_us"]),
                      speed=int(spec.get("speed", 0)), accel=int(spec.get("accel", 0)))
        if not 500 <= servo.min_us < servo.max_us <= 2500:
            raise ServoMapError(f"servo map {path}: '{name}' needs 500 <= min_us < max_us <= 2500 us")
        if not servo.min_us <= servo.neutral_us <= servo.max_us:
            raise ServoMapError(f"servo map {path}: '{name}' neutral_us outside [min_us, max_us]")
        if servo.min_angle == servo.max_angle:
            raise ServoMapError(f"servo map {path}: '{name}' has an empty angle range")
        if not 0 <= servo.channel < 24:
            raise ServoMapError(f"servo map {path}: '{name}' channel must be 0..23")
        servos[name] = servo
    absent = [n for n in SERVO_NAMES if n not in servos]
    if absent:
        raise ServoMapError(f"servo map {path} lacks the rig's servos: {', '.join(absent)}")
    channels = [s.channel for s in servos.values()]
    if len(set(channels)) != len(channels):
        raise ServoMapError(f"servo map {path}: two servos share a channel ({channels})")
    return servos
