"""sequencer_node: the grasp-shake-regrasp state machine (s2l_tasks.sequencer) on ROS 2.

Action servers `regrasp` (s2l_msgs/action/Regrasp: the paper's Task III) and `collect_trials`
(s2l_msgs/action/CollectTrials: labelled training trials); service `sequencer/abort`
(std_srvs/Trigger). Publishes task/state, trial/events, servo/command and task/goals (a
GoalEvent when a goal is accepted, rejected or finished, with its goal and result, so that a
recording holds them); listens to com/estimate and, in simulation, sim/truth for the bar's tilt.
It watches servo_driver's bus on /diagnostics (`<servo_driver>: bus`, its "connected" and
"connects" values): a goal waits up to `servo_wait_s` for a disconnected bus, and the bus lost
or reconnected during a goal ABORTs it ("servo bus lost: ..."), so that no trial whose motions
the Maestro did not get is completed. Names are relative (/s2l/... in the default namespace).
The machine is ticked on the node clock, so it runs on sim time under use_sim_time.
With `max_shakes` > 1 a regrasp goal whose calibrated estimate is unsure shakes again (re-grasped
first unless `reshake_regrasp` is false) and fuses the shakes' evidence (s2l_tasks.sequencer);
the result's `shakes` and `confidence` say what it decided on.

    ros2 run s2l_tasks sequencer_node --ros-args -p primitives:=my_primitives.yaml
"""
from __future__ import annotations

import math
import time

from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Duration as DurationMsg
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.task import Future
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from s2l_common.contract import NS_PER_S, TRIAL_EVENT_KINDS, set_stamp
from s2l_common.node_main import run_node
from s2l_common.params import Param, ParameterError, ParamSchema
from s2l_common.plain import flow_yaml, message_plain
from s2l_common.topics import DIAGNOSTICS, qos_profile
from s2l_inference.core.reshake import DEFAULT_ERROR_RATE
from s2l_msgs.action import CollectTrials, Regrasp
from s2l_msgs.msg import ComEstimate, GoalEvent, SimTruth, TaskState, TrialEvent

from .primitives import PrimitivesError, load_primitives
from .sequencer import (
    MAX_SHAKES_LIMIT,
    Estimate,
    Finished,
    Outcome,
    PublishEvent,
    ReshakePolicy,
    SendMotion,
    Sequencer,
    ServoBus,
    StateChange,
)

PARAMS = ParamSchema(
    Param("primitives", "", "motion primitives YAML (empty: the package's config/primitives.yaml)",
          read_only=True),
    Param("tick_rate_hz", 50.0, "rate at which the state machine is advanced", min=1.0, max=1000.0,
          read_only=True),
    Param("state_rate_hz", 1.0, "rate of task/state while a state lasts", min=0.1, max=100.0,
          read_only=True),
    Param("servo_driver", "servo_driver", "name of the servo_driver node (in this namespace) whose "
          "'<name>: bus' diagnostics are watched; empty = the servo bus is not watched", read_only=True),
    Param("servo_wait_s", 10.0, "how long a goal waits for a disconnected servo bus before it is "
          "aborted [s]", min=0.0, max=600.0, read_only=True),
    Param("max_shakes", 1, "re-shake when unsure: the most shakes per regrasp decision (1 = the paper's "
          "single shot; needs a calibrated readout)", min=1, max=MAX_SHAKES_LIMIT, read_only=True),
    Param("reshake_error_rate", DEFAULT_ERROR_RATE, "re-shake while the fused confidence is below "
          "1 - reshake_error_rate (the accepted share of wrong decisions)", min=1e-4, max=0.5, read_only=True),
    Param("reshake_regrasp", True, "re-grasp the object at the same place before each re-shake (independent "
          "shakes); false = shake the same grasp again (faster, but it repeats the grasp's variability)",
          read_only=True),
)

def _to_time_msg(t: float):
    from builtin_interfaces.msg import Time

    msg = Time()
    set_stamp(msg, round(t * NS_PER_S))
    return msg


class SequencerNode(Node):
    def __init__(self, **node_kwargs):
        super().__init__("sequencer_node", **node_kwargs)
        self.p = PARAMS.declare(self)
        try:
            self.seq = Sequencer(load_primitives(self.p.primitives or None),
                                 ReshakePolicy(self.p.max_shakes, self.p.reshake_error_rate, self.p.reshake_regrasp))
        except PrimitivesError as exc:
            raise ParameterError(f"parameter 'primitives': {exc}") from None
        self.cmd_pub = self.create_publisher(JointTrajectory, "servo/command", qos_profile("servo/command"))
        self.event_pub = self.create_publisher(TrialEvent, "trial/events", qos_profile("trial/events"))
        self.state_pub = self.create_publisher(TaskState, "task/state", qos_profile("task/state"))
        self.goal_pub = self.create_publisher(GoalEvent, "task/goals", qos_profile("task/goals"))
        self.create_subscription(ComEstimate, "com/estimate", self.on_estimate, qos_profile("com/estimate"))
        self.create_subscription(SimTruth, "sim/truth", self.on_truth, qos_profile("sim/truth"))
        self._servo_fqn = (f"{self.get_namespace().rstrip('/')}/{self.p.servo_driver}"
                           if self.p.servo_driver else "")
        self._bus_wait: tuple[Future, float] | None = None   # a goal waiting for the servo bus
        if self._servo_fqn:
            self.create_subscription(DiagnosticArray, DIAGNOSTICS.name, self.on_diagnostics,
                                     qos_profile(DIAGNOSTICS.name))
        self.create_service(Trigger, "sequencer/abort", self.on_abort)
        self._goal = None            # the running goal handle
        self._done: Future | None = None
        self._goal_meta = ("", math.nan, "")   # container, payload mass, label for the events
        self._counter = 0
        # Under use_sim_time the clock reads 0 until the first /clock: a goal waits for it, or its
        # state timeouts would see the jump from 0 to the simulation's epoch.
        self._clock_ready = Future()
        self.action_names = {Regrasp: self.resolve_service_name("regrasp"),
                             CollectTrials: self.resolve_service_name("collect_trials")}
        ActionServer(self, Regrasp, "regrasp", execute_callback=self.execute_regrasp,
                     goal_callback=lambda goal: self.on_goal(Regrasp, goal),
                     cancel_callback=lambda _g: CancelResponse.ACCEPT,
                     feedback_pub_qos_profile=qos_profile("action_feedback"))
        ActionServer(self, CollectTrials, "collect_trials", execute_callback=self.execute_collect,
                     goal_callback=lambda goal: self.on_goal(CollectTrials, goal),
                     cancel_callback=lambda _g: CancelResponse.ACCEPT,
                     feedback_pub_qos_profile=qos_profile("action_feedback"))
        self.create_timer(1.0 / self.p.tick_rate_hz, self.on_tick)
        self.create_timer(1.0 / self.p.state_rate_hz, self.publish_state)
        self.get_logger().info(f"sequencer ready, primitives from {self.seq.p.source}")

    # --- time and ids ----------------------------------------------------------------------
    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def new_trial_id(self, now: float) -> str:
        """<UTC time of the goal>-<counter>, e.g. 20261214T101500-0003 (unique across sessions)."""
        self._counter += 1
        return f"{time.strftime('%Y%m%dT%H%M%S', time.gmtime(now))}-{self._counter:04d}"

    # --- inputs ----------------------------------------------------------------------------
    def on_estimate(self, msg: ComEstimate) -> None:
        if msg.provisional:   # anytime decoding: the window still grows; the decision follows
            return
        self.seq.on_estimate(Estimate(msg.trial_id, msg.status, msg.label, msg.offset, msg.margin,
                                      float(msg.confidence), tuple(msg.target_labels),
                                      tuple(float(v) for v in msg.target_distances),
                                      tuple(float(v) for v in msg.target_p_values)))

    def on_truth(self, msg: SimTruth) -> None:
        self.seq.on_tilt(msg.tilt_deg)

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """servo_driver's bus status -> the machine (its own servo_driver: by fully qualified name)."""
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if values.get("node") != self._servo_fqn or "connects" not in values:
                continue
            bus = ServoBus(values.get("connected") == "True", int(values["connects"]), status.message)
            if self.seq.bus is None or (bus.connected, bus.connects) != (self.seq.bus.connected, self.seq.bus.connects):
                self.get_logger().info(f"servo bus: {status.message} ({bus.connects} connect(s))")
            self.seq.on_servo_bus(bus)

    def on_goal(self, action_type, goal) -> GoalResponse:
        if self.seq.busy:
            reason = f"busy in {self.seq.state}"
            self.get_logger().warning(f"goal rejected: {reason}")
            self._goal_event(action_type, GoalEvent.REJECTED, goal, detail=reason)
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def on_abort(self, _req, response):
        actions = self.seq.cancel(self.now(), "abort requested")
        self.carry_out(actions)
        response.success = bool(actions)
        response.message = "aborted" if actions else "idle: nothing to abort"
        return response

    # --- actions ---------------------------------------------------------------------------
    async def execute_regrasp(self, goal_handle):
        self._goal_event(Regrasp, GoalEvent.ACCEPTED, goal_handle.request, goal_handle)
        self._goal_meta = (goal_handle.request.container, math.nan, "")
        outcome = await self._run(goal_handle, lambda now: self.seq.start_regrasp(now, self.new_trial_id(now)))
        result = Regrasp.Result(success=outcome[0], message=outcome[1], label=self.seq.outcome.label,
                                offset=float(self.seq.outcome.offset),
                                tilt_before_deg=float(self.seq.outcome.tilt_before_deg),
                                tilt_after_deg=float(self.seq.outcome.tilt_after_deg),
                                trial_id=(self.seq.outcome.trial_ids or [self.seq.trial_id])[0],
                                shakes=int(self.seq.outcome.shakes),
                                confidence=float(self.seq.outcome.confidence))
        return self._finished(Regrasp, goal_handle, result)

    async def execute_collect(self, goal_handle):
        req = goal_handle.request
        self._goal_event(CollectTrials, GoalEvent.ACCEPTED, req, goal_handle)
        self._goal_meta = (req.container, req.payload_mass_g, req.label)
        if req.count == 0:
            goal_handle.abort()
            return self._finished(CollectTrials, goal_handle, CollectTrials.Result(
                collected=0, trial_ids=[], message="count must be >= 1"))
        _, message = await self._run(
            goal_handle, lambda now: self.seq.start_collect(now, [self.new_trial_id(now) for _ in range(req.count)]))
        done = list(self.seq.outcome.completed)
        return self._finished(CollectTrials, goal_handle,
                              CollectTrials.Result(collected=len(done), trial_ids=done, message=message))

    def _finished(self, action_type, goal_handle, result):
        """Record the goal's end (its final status is set by now) and hand the result back."""
        self._goal_event(action_type, GoalEvent.FINISHED, goal_handle.request, goal_handle,
                         result=result, detail=result.message)
        return result

    def _goal_event(self, action_type, kind: int, goal, goal_handle=None, result=None, detail: str = "") -> None:
        """Publish one GoalEvent on task/goals (see s2l_msgs/msg/GoalEvent.msg)."""
        msg = GoalEvent(action=self.action_names[action_type], kind=kind, goal=flow_yaml(message_plain(goal)),
                        result=flow_yaml(message_plain(result)) if result is not None else "", detail=detail)
        if goal_handle is not None:
            msg.goal_id = goal_handle.goal_id
            msg.status = GoalStatus.STATUS_ACCEPTED if kind == GoalEvent.ACCEPTED else int(goal_handle.status)
        else:
            msg.status = GoalStatus.STATUS_UNKNOWN
        msg.header.stamp = self.get_clock().now().to_msg()
        self.goal_pub.publish(msg)

    async def _run(self, goal_handle, start):
        self._goal = goal_handle
        self._done = Future()
        if not self._clock_ready.done():
            self.get_logger().info("goal waits for the clock (/clock under use_sim_time)")
            await self._clock_ready
        bus = self.seq.bus
        if bus is not None and not bus.connected:
            self.get_logger().warning(f"goal waits up to {self.p.servo_wait_s:g} s for the servo bus ({bus.detail})")
            self._bus_wait = (Future(), self.now() + self.p.servo_wait_s)
            if not await self._bus_wait[0]:
                goal_handle.abort()
                self._goal = None
                message = f"servo bus not connected after {self.p.servo_wait_s:g} s: {self.seq.bus.detail}"
                self.seq.outcome = Outcome(message=message)
                self.get_logger().error(f"goal aborted: {message}")
                return False, message
        try:
            self.carry_out(start(self.now()))
        except (RuntimeError, ValueError) as exc:
            goal_handle.abort()
            return False, str(exc)
        success, message = await self._done
        if success:
            goal_handle.succeed()
        elif goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        self._goal = None
        return success, message

    def on_tick(self) -> None:
        if not self._clock_ready.done():
            if self.now() <= 0.0:
                return
            self._clock_ready.set_result(True)
        if self._bus_wait is not None:
            waiting, deadline = self._bus_wait
            if self.seq.bus.connected or self.now() > deadline:
                self._bus_wait = None
                waiting.set_result(self.seq.bus.connected)
            return
        if self._goal is not None and self._goal.is_cancel_requested and self.seq.busy:
            self.carry_out(self.seq.cancel(self.now(), "goal cancelled"))
            return
        self.carry_out(self.seq.tick(self.now()))

    def carry_out(self, actions) -> None:
        for action in actions:
            if isinstance(action, SendMotion):
                self.cmd_pub.publish(self._trajectory(action))
            elif isinstance(action, PublishEvent):
                self._publish_event(action)
            elif isinstance(action, StateChange):
                self.get_logger().info(f"{action.state}: {action.detail}")
                self.publish_state()
                self._feedback(action)
            elif isinstance(action, Finished) and self._done is not None and not self._done.done():
                self._done.set_result((action.success, action.message))

    def _trajectory(self, motion: SendMotion) -> JointTrajectory:
        msg = JointTrajectory(joint_names=list(motion.names))
        msg.header.stamp = _to_time_msg(motion.start)
        for t, positions in zip(motion.times, motion.points):
            point = JointTrajectoryPoint(positions=[float(p) for p in positions], time_from_start=DurationMsg())
            set_stamp(point.time_from_start, round(t * NS_PER_S))
            msg.points.append(point)
        return msg

    def _publish_event(self, ev: PublishEvent) -> None:
        container, mass, label = self._goal_meta
        msg = TrialEvent(trial_id=ev.trial_id, kind=TRIAL_EVENT_KINDS[ev.kind], container=container,
                         payload_mass_g=float(mass), label=label, detail=ev.detail)
        msg.header.stamp = _to_time_msg(ev.stamp)
        self.event_pub.publish(msg)

    def _feedback(self, change: StateChange) -> None:
        if self._goal is None:
            return
        if isinstance(self._goal.request, Regrasp.Goal):
            self._goal.publish_feedback(Regrasp.Feedback(state=change.state, detail=change.detail))
        else:
            self._goal.publish_feedback(CollectTrials.Feedback(done=len(self.seq.outcome.completed),
                                                               state=change.state))

    def publish_state(self) -> None:
        msg = TaskState(state=self.seq.state, trial_id=self.seq.trial_id, detail=self.seq.detail)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.state_pub.publish(msg)


def main(args=None):
    return run_node(SequencerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
