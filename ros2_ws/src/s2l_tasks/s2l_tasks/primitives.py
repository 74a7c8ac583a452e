"""Motion primitives of the grasp-shake-regrasp sequence, from a YAML file (ROS-free).

The paper keeps every motion open loop: approach, grasp, lift, the shake impulse, release and
the regrasp are prescribed primitives, and the inferred COM only chooses which reposition
primitive runs (Sec. 3.3). A primitive is a list of waypoints `{t: s, <servo>: rad, ...}`
(times from the primitive's start; a waypoint that omits a servo leaves it where it is).
See config/primitives.yaml for the file format.
"""
from __future__ import annotations

import pathlib
from dataclasses import dataclass

import yaml

from s2l_common.paths import package_file

SERVOS = ("shake", "bend_left", "bend_right", "gripper")
MOTION_STATES = ("STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RELEASE", "REPOSITION", "REGRASP")
ALL_STATES = MOTION_STATES + ("RINGDOWN", "INFER", "DONE", "ABORT")
FORMAT_VERSION = 1


class PrimitivesError(ValueError):
    """The primitives file is missing or invalid; the message names the entry to fix."""


@dataclass(frozen=True)
class Waypoint:
    t: float
    positions: dict  # servo -> rad


@dataclass(frozen=True)
class Primitive:
    name: str
    waypoints: tuple

    @property
    def duration(self) -> float:
        return self.waypoints[-1].t if self.waypoints else 0.0

    def joint_names(self) -> list[str]:
        return [s for s in SERVOS if any(s in w.positions for w in self.waypoints)]

    def trajectory(self, current: dict) -> tuple[list[str], list[float], list[list[float]]]:
        """(joint names, times, positions) with omitted joints filled from the previous
        waypoint (or `current`), ready for a JointTrajectory."""
        names = self.joint_names()
        last = {n: current.get(n, 0.0) for n in names}
        times, points = [], []
        for w in self.waypoints:
            last = {**last, **w.positions}
            times.append(w.t)
            points.append([last[n] for n in names])
        return names, times, points

    def final(self, current: dict) -> dict:
        out = dict(current)
        for w in self.waypoints:
            out.update(w.positions)
        return out


@dataclass(frozen=True)
class Primitives:
    motions: dict                        # state name (lower case) -> Primitive
    reposition: dict                     # inferred label -> Primitive
    timeouts: dict                       # state -> s
    settle_s: float = 0.5
    ringdown_s: float = 3.0
    source: str = ""
    final_settle_s: float = 2.0      # extra wait after the last LIFT, so the tilt is read at rest

    def motion(self, state: str) -> Primitive:
        return self.motions[state.lower()]


def _parse_primitive(name: str, spec, where: str) -> Primitive:
    if not isinstance(spec, list) or not spec:
        raise PrimitivesError(f"{where}: primitive '{name}' must be a non-empty list of waypoints")
    waypoints, last_t = [], -1.0
    for k, wp in enumerate(spec):
        if not isinstance(wp, dict) or "t" not in wp:
            raise PrimitivesError(f"{where}: {name}[{k}] needs a time 't' (s from the primitive's start)")
        t = float(wp["t"])
        if t < 0 or t < last_t:
            raise PrimitivesError(f"{where}: {name}[{k}].t = {t} must be >= 0 and not decrease")
        unknown = [j for j in wp if j != "t" and j not in SERVOS]
        if unknown:
            raise PrimitivesError(f"{where}: {name}[{k}] names unknown servo(s) {unknown}; servos: {list(SERVOS)}")
        waypoints.append(Waypoint(t, {j: float(v) for j, v in wp.items() if j != "t"}))
        last_t = t
    return Primitive(name, tuple(waypoints))


def default_primitives_path() -> pathlib.Path:
    return package_file("s2l_tasks", "config/primitives.yaml", pathlib.Path(__file__).resolve().parents[1])


def load_primitives(path=None) -> Primitives:
    path = pathlib.Path(path) if path else default_primitives_path()
    where = str(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise PrimitivesError(f"primitives file {path} not found; set primitives:=/path/to/primitives.yaml") from None
    except yaml.YAMLError as exc:
        raise PrimitivesError(f"{where} is not valid YAML: {exc}") from None
    if not isinstance(doc, dict) or doc.get("version") != FORMAT_VERSION:
        raise PrimitivesError(f"{where}: expected 'version: {FORMAT_VERSION}' at the top")
    prims = doc.get("primitives") or {}
    needed = [s.lower() for s in MOTION_STATES if s != "REPOSITION"]
    missing = [n for n in needed if n not in prims]
    if missing:
        raise PrimitivesError(f"{where}: primitives lacks {', '.join(missing)}")
    motions = {n: _parse_primitive(n, prims[n], where) for n in needed}
    if "shake" not in motions["shake"].joint_names():
        raise PrimitivesError(f"{where}: the 'shake' primitive must move the shake servo")
    reposition = {str(label): _parse_primitive(f"reposition[{label}]", spec, where)
                  for label, spec in (doc.get("reposition") or {}).items()}
    if not reposition:
        raise PrimitivesError(f"{where}: 'reposition' needs a primitive per inferred label (e.g. '+4')")
    timeouts = {str(k).upper(): float(v) for k, v in (doc.get("timeouts") or {}).items()}
    unknown = [k for k in timeouts if k not in ALL_STATES]
    if unknown:
        raise PrimitivesError(f"{where}: timeouts for unknown state(s) {unknown}; states: {list(ALL_STATES)}")
    absent = [s for s in ALL_STATES if s not in ("DONE", "ABORT") and s not in timeouts]
    if absent:
        raise PrimitivesError(f"{where}: every state needs a timeout; missing: {', '.join(absent)}")
    if any(v <= 0 for v in timeouts.values()):
        raise PrimitivesError(f"{where}: timeouts must be > 0 s")
    return Primitives(motions, reposition, timeouts, float(doc.get("settle_s", 0.5)),
                      float(doc.get("ringdown_s", 3.0)), where, float(doc.get("final_settle_s", 2.0)))
