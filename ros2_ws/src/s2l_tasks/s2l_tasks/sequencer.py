"""The grasp -> lift -> shake -> infer -> regrasp state machine (ROS-free).

    STANDBY -> APPROACH -> GRASP -> LIFT -> SHAKE -> RINGDOWN -> INFER -> RELEASE
            -> REPOSITION (bend toward the inferred COM) -> REGRASP -> LIFT -> DONE
    any state --(timeout, error, cancel, servo bus lost)--> ABORT (safe hold: shake to neutral, others hold)

`collect` runs STANDBY..RINGDOWN -> RELEASE `count` times (labelled training trials).

Re-shake when unsure (:class:`ReshakePolicy`, issue 14): when the (fused) estimate's calibrated
confidence is below ``1 - error_rate`` and fewer than ``max_shakes`` shakes were made, INFER is
followed by another shake of the same object - re-grasped first (RELEASE -> APPROACH -> GRASP
-> LIFT at the same place; the default, because this rig's variability is per grasp) or in the
same grasp - as its own trial (``<trial id>-s2``, ...). The shakes' estimates are fused by
summed evidence, Fisher's combination of their conformal p-values (core/reshake.py); the
offset is the mean of theirs. Estimates without a calibration (NaN confidence) are never
re-shaken.

The class never sleeps and never reads a clock: the node calls `tick(now)` (node clock, so sim
time and replay work) and feeds `on_estimate()` / `on_tilt()`; every call returns the actions
the node must carry out (send a motion, publish a TrialEvent, report a state, finish).

The servo bus is watched through ``on_servo_bus()`` (servo_driver's connection and its count of
connects): a goal's motions are only played if the bus stays connected from the goal's start,
so a trial during which the Maestro was lost (a trajectory servo_driver dropped) is ABORTED,
never completed as if the arm had moved. Without any report (no servo_driver) nothing is watched.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from s2l_common.contract import reshake_trial_id
from s2l_inference.core.reshake import DEFAULT_ERROR_RATE, check_error_rate, fuse, threshold_of

from .primitives import Primitive, Primitives

# Trajectories are stamped this far ahead so that servo_driver has them before they start.
MOTION_LEAD_S = 0.05

REGRASP_SEQUENCE = ("STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER", "RELEASE",
                    "REPOSITION", "REGRASP", "LIFT", "DONE")
COLLECT_SEQUENCE = ("STANDBY", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "RELEASE")


@dataclass
class SendMotion:
    primitive: Primitive
    start: float                  # node-clock time at which the trajectory starts
    names: list
    times: list
    points: list


@dataclass
class PublishEvent:
    kind: str                     # "SHAKE_START" | "SHAKE_END" | "WINDOW_END" | "ABORTED"
    stamp: float
    trial_id: str
    detail: str = ""


@dataclass
class StateChange:
    state: str
    trial_id: str
    detail: str


@dataclass
class Finished:
    success: bool
    message: str


@dataclass
class Estimate:
    """What the sequencer needs from a ComEstimate."""
    trial_id: str
    status: str
    label: str
    offset: float
    margin: float
    confidence: float = math.nan
    target_labels: tuple = ()
    target_distances: tuple = ()
    target_p_values: tuple = ()

    @property
    def calibrated(self) -> bool:
        """Whether the estimate carries the evidence a re-shake fuses."""
        return (math.isfinite(self.confidence) and len(self.target_p_values) == len(self.target_labels) > 0)


#: the most shakes a ReshakePolicy may ask for
MAX_SHAKES_LIMIT = 5
#: the states of one more shake: re-grasped at the same place first, or in the same grasp
RESHAKE_REGRASP = ("RELEASE", "APPROACH", "GRASP", "LIFT", "SHAKE", "RINGDOWN", "INFER")
RESHAKE_SAME_GRASP = ("SHAKE", "RINGDOWN", "INFER")


@dataclass(frozen=True)
class ReshakePolicy:
    """When the regrasp goal shakes again (module text).

    max_shakes    shakes per decision (1: the paper's single shot, never re-shake)
    error_rate    accepted error rate: shake again while the confidence is below 1 - error_rate
    regrasp       re-grasp before each re-shake (independent shakes) or shake the same grasp
    """
    max_shakes: int = 1
    error_rate: float = DEFAULT_ERROR_RATE
    regrasp: bool = True

    def __post_init__(self) -> None:
        if not 1 <= int(self.max_shakes) <= MAX_SHAKES_LIMIT:
            raise ValueError(f"max_shakes must be 1..{MAX_SHAKES_LIMIT}, got {self.max_shakes}")
        check_error_rate(self.error_rate)


@dataclass
class ServoBus:
    """What the sequencer needs from servo_driver's bus diagnostics."""
    connected: bool
    connects: int          # times the driver (re)connected since it started
    detail: str = ""


@dataclass
class Outcome:
    label: str = ""
    offset: float = math.nan
    margin: float = math.nan
    tilt_before_deg: float = math.nan
    tilt_after_deg: float = math.nan
    confidence: float = math.nan
    shakes: int = 0
    trial_ids: list = field(default_factory=list)
    completed: list = field(default_factory=list)   # trials whose ringdown window was recorded
    message: str = ""


class Sequencer:
    def __init__(self, primitives: Primitives, reshake: ReshakePolicy | None = None):
        self.p = primitives
        self.reshake = reshake or ReshakePolicy()
        self.state = "STANDBY"
        self.detail = "idle"
        self.trial_id = ""
        self.commanded = primitives.motion("STANDBY").final({})
        self.outcome = Outcome()
        self._plan: list[str] = []
        self._step = 0
        self._entered = 0.0
        self._done_at: float | None = None
        self._shake_end: float | None = None
        self._estimate: Estimate | None = None
        self._shakes: list[Estimate] = []      # the decision's estimates so far (re-shake)
        self._tilt = math.nan
        self._trial_queue: list[str] = []
        self.busy = False
        self.bus: ServoBus | None = None        # the latest servo bus report (None: never seen)
        self._bus_connects: int | None = None   # its connect count when the goal started

    # --- starting ----------------------------------------------------------------------
    def start_regrasp(self, now: float, trial_id: str) -> list:
        return self._start(now, list(REGRASP_SEQUENCE), [trial_id])

    def start_collect(self, now: float, trial_ids: list[str]) -> list:
        if not trial_ids:
            raise ValueError("collect needs at least one trial")
        return self._start(now, list(COLLECT_SEQUENCE) * len(trial_ids) + ["DONE"], trial_ids)

    def _start(self, now, plan, trial_ids) -> list:
        if self.busy:
            raise RuntimeError(f"sequencer busy in {self.state} (trial {self.trial_id})")
        for state in set(plan) - {"DONE"}:
            if state in ("RINGDOWN", "INFER"):
                continue
            need = (self.p.motion(state).duration if state != "REPOSITION" else
                    max(p.duration for p in self.p.reposition.values())) + self.p.settle_s + MOTION_LEAD_S
            if self.p.timeouts[state] <= need:
                raise ValueError(f"timeout of {state} ({self.p.timeouts[state]} s) is shorter than its motion "
                                 f"({need:.2f} s)")
        self.busy = True
        self._bus_connects = self.bus.connects if self.bus is not None else None
        self.outcome = Outcome(trial_ids=list(trial_ids))
        self._trial_queue = list(trial_ids)
        self._plan, self._step = plan, -1
        self._estimate = None
        self._shakes = []
        return self._advance(now)

    # --- inputs ------------------------------------------------------------------------
    def on_estimate(self, estimate: Estimate) -> None:
        if estimate.trial_id == self.trial_id:
            self._estimate = estimate

    def on_tilt(self, tilt_deg: float) -> None:
        self._tilt = tilt_deg

    def on_servo_bus(self, bus: ServoBus) -> None:
        """servo_driver's latest bus report; a lost bus ABORTs the running goal at the next tick."""
        self.bus = bus

    def bus_problem(self) -> str | None:
        """Why the servo bus cannot be trusted for the running goal (None: fine or not watched)."""
        bus = self.bus
        if bus is None:
            return None
        if not bus.connected:
            return f"servo bus lost: {bus.detail or 'servo_driver not connected to the Maestro'}"
        if self._bus_connects is not None and bus.connects != self._bus_connects:
            return (f"servo bus lost and reconnected during the goal ({bus.connects - self._bus_connects} "
                    "reconnect(s)): the arm did not follow every motion")
        return None

    def cancel(self, now: float, reason: str = "cancelled") -> list:
        return self._abort(now, reason) if self.busy else []

    # --- the machine -------------------------------------------------------------------
    def tick(self, now: float) -> list:
        if not self.busy:
            return []
        problem = self.bus_problem()
        if problem:
            return self._abort(now, problem)
        if now - self._entered > self.p.timeouts.get(self.state, math.inf):
            return self._abort(now, f"timeout in {self.state} after {self.p.timeouts[self.state]:g} s")
        if self.state == "INFER":
            est = self._estimate
            if est is None:
                return []
            self._estimate = None
            if est.status != "ok":
                if not self._shakes:
                    return self._abort(now, f"no COM estimate: {est.status}")
                # a re-shake that gave no estimate: the decision of the shakes before it stands
                self.outcome.message = f"re-shake {len(self._shakes) + 1} gave no estimate ({est.status})"
            else:
                self._shakes.append(est)
                self._decide()
                if self._unsure():
                    return self._shake_again(now)
            if self._plan_contains_next("REPOSITION") and self.outcome.label not in self.p.reposition:
                return self._abort(now, f"no reposition primitive for inferred label '{self.outcome.label}' "
                                        f"(have: {', '.join(sorted(self.p.reposition))})")
            return self._advance(now)
        if self._done_at is not None and now >= self._done_at:
            actions = []
            if self.state == "RINGDOWN":
                actions.append(PublishEvent("WINDOW_END", self._done_at, self.trial_id))
                self.outcome.completed.append(self.trial_id)
            return actions + self._advance(now)
        return []

    def _fusable(self) -> list[Estimate]:
        """The shakes whose evidence can be fused: calibrated, over the first shake's candidates."""
        first = tuple(self._shakes[0].target_labels)
        return [e for e in self._shakes if e.calibrated and tuple(e.target_labels) == first]

    def _decide(self) -> None:
        """The outcome from the estimates so far: one shake as it is; several fused (module text).

        A shake that cannot be fused with the first (an uncalibrated estimate, other candidates:
        the readout was swapped mid-goal) is decided on alone, and no further shake is made.
        """
        o, shakes = self.outcome, self._shakes
        last = shakes[-1]
        usable = self._fusable()
        o.shakes = len(shakes)
        if len(usable) < 2 or usable[-1] is not last:
            o.label, o.offset, o.margin, o.confidence = last.label, last.offset, last.margin, last.confidence
            return
        fused = fuse(last.target_labels, [e.target_p_values for e in usable], [e.target_distances for e in usable])
        o.label, o.confidence, o.margin = fused.label, fused.confidence, math.nan
        o.offset = float(sum(e.offset for e in usable) / len(usable))

    def _unsure(self) -> bool:
        """Whether the regrasp goal shakes again (the policy, and every shake so far calibrated
        among the same candidates)."""
        pol, shakes = self.reshake, self._shakes
        if pol.max_shakes <= len(shakes) or not self._plan_contains_next("RELEASE"):
            return False
        if len(self._fusable()) != len(shakes):
            return False
        return self.outcome.confidence < threshold_of(pol.error_rate)

    def _shake_again(self, now: float) -> list:
        """Insert one more shake after INFER, as trial <first id>-s<k>."""
        first = self.outcome.trial_ids[0]
        new_id = reshake_trial_id(first, len(self._shakes))
        self.outcome.trial_ids.append(new_id)
        states = RESHAKE_REGRASP if self.reshake.regrasp else RESHAKE_SAME_GRASP
        self._plan[self._step + 1:self._step + 1] = list(states)
        if self.reshake.regrasp:
            self._trial_queue.insert(0, new_id)   # APPROACH takes it
        else:
            self.trial_id = new_id
            self._estimate = None
        return self._advance(now)

    def _plan_contains_next(self, state: str) -> bool:
        return self._step + 1 < len(self._plan) and self._plan[self._step + 1] == state

    def _advance(self, now: float) -> list:
        # The bar's tilt at rest: before = at the end of the ringdown (3 s after the shake, the
        # grasp's swing has died out; with re-shakes, the last grasp's: the one the regrasp moves
        # from); after = at the end of the last LIFT's settle.
        if self.busy and self.state == "RINGDOWN":
            self.outcome.tilt_before_deg = self._tilt
        if self.busy and self.state == "LIFT" and self._plan_contains_next("DONE"):
            self.outcome.tilt_after_deg = self._tilt
        self._step += 1
        state = self._plan[self._step]
        self._entered, self._done_at = now, None
        actions: list = []
        if state == "APPROACH":
            self.trial_id = self._trial_queue.pop(0)
            self._estimate = None
        detail = ""
        if state == "DONE":
            self.state, self.detail = state, self._summary()
            self.busy = False
            return actions + [StateChange(state, self.trial_id, self.detail),
                              Finished(True, self.detail)]
        if state == "RINGDOWN":
            self._done_at = self._shake_end + self.p.ringdown_s
            detail = f"recording the {self.p.ringdown_s:g} s ringdown"
        elif state == "INFER":
            detail = "waiting for the COM estimate"
        else:
            prim = (self.p.reposition[self.outcome.label] if state == "REPOSITION"
                    else self.p.motion(state))
            start = now + MOTION_LEAD_S
            names, times, points = prim.trajectory(self.commanded)
            self.commanded = prim.final(self.commanded)
            actions.append(SendMotion(prim, start, names, times, points))
            if state == "SHAKE":
                self._shake_end = start + prim.duration
                self._done_at = self._shake_end
                actions.append(PublishEvent("SHAKE_START", start, self.trial_id))
                actions.append(PublishEvent("SHAKE_END", self._shake_end, self.trial_id))
            else:
                self._done_at = start + prim.duration + self.p.settle_s
                if state == "LIFT" and self._plan_contains_next("DONE"):
                    self._done_at += self.p.final_settle_s
            detail = prim.name if state != "REPOSITION" else f"toward inferred {self.outcome.label}"
        self.state, self.detail = state, detail
        return [StateChange(state, self.trial_id, detail)] + actions

    def _abort(self, now: float, reason: str) -> list:
        actions = []
        if self.trial_id and self.state not in ("DONE",):
            actions.append(PublishEvent("ABORTED", now, self.trial_id, reason))
        # safe hold: stop the shake servo at neutral, keep everything else where it is
        hold = dict(self.commanded)
        hold["shake"] = 0.0
        names = list(hold)
        actions.append(SendMotion(Primitive("hold", ()), now, names, [0.0], [[hold[n] for n in names]]))
        self.commanded = hold
        self.state, self.detail = "ABORT", reason
        self.busy = False
        self.outcome.message = reason
        return [StateChange("ABORT", self.trial_id, reason)] + actions + [Finished(False, reason)]

    def _summary(self) -> str:
        o = self.outcome
        if o.label:
            how = (f"margin {o.margin:.2f}" if o.shakes <= 1 else
                   f"{o.shakes} shakes fused, confidence {o.confidence:.2f}")
            if o.message:   # a re-shake that gave no estimate
                how += f"; {o.message}"
            return (f"inferred {o.label} (offset {o.offset:+.2f}, {how}); "
                    f"tilt {o.tilt_before_deg:.2f} -> {o.tilt_after_deg:.2f} deg")
        return f"{len(o.trial_ids)} trial(s) done"
