#!/usr/bin/env python3
"""Fault campaign (reliability issue, item 8): live CollectTrials on the simulated rig, faster than
real time, while faults are injected on a schedule; every trial a fault touches must be aborted or
flagged, never decoded as if clean, and the graph must return to service by itself.

    scripts/s2l-run python bench/bench_faults.py                    # 100 trials, seed 1
    scripts/s2l-run python bench/bench_faults.py --seed 2 --trials 100 --rate-factor 3

1. A readout (60 g on the bar, trained on generated trials at o = -3/+3 with s2l-sim generate +
   s2l-train, as tests/e2e/test_live_graph.py does) cached in out/bench/faults/readout.
2. The whole sim graph (config/sim_graph.yaml; render, camera and viewer off) with the payload at
   +3, decoding among -3/+3; CollectTrials goals until --trials trials have started.
3. The schedule (printed first, scaled to --trials; offsets jittered by --seed), each fault in
   its own trial, injected when that trial reaches the phase (task/state, or the readout window
   after SHAKE_END, on sim time):
   - servo_unplug: rig_sim/fault/unplug_maestro mid-trajectory (GRASP, SHAKE, LIFT);
   - gap, nan: rig_sim/fault/drop_samples and nan_burst inside the trial's readout window;
   - recorder_kill: the recorder SIGKILLed, restarted by the campaign (as a supervisor) 1 s later;
   - inference_kill: inference_node SIGKILLed (at the shake, and mid-window), restarted later;
   - disk_full: the recorder restarted under RLIMIT_FSIZE (its bag file cannot grow past the
     limit: EFBIG, as on a full disk); when its diagnostics report the write error the
     supervisor restarts it without the limit (space freed).
   Every span is in sim time: rig_sim answers with its sample range; kills and restarts are
   stamped on the campaign's sim clock.
4. Judged per trial (trial ids, TrialEvents, ComEstimates, SimTruth): a trial touched by an
   estimate-path fault (servo: its motion from APPROACH to its window's end; gap/nan: its readout
   window; inference: SHAKE_END to its window's end while the node was down) must be ABORTED
   with a reason or get an estimate whose status is not "ok" (or none); an "ok" one is silently
   wrong. Recorder faults leave the estimates alone (their trials must decode as usual); they
   show in the bags. Service is restored when the first trial started after a fault's span ends
   decodes ok. The bags (every recording folder) are recovered with `s2l-bag recover` where
   needed and read back with rosbags: messages lost per topic against what the campaign
   received itself (bending blocks against the sim's block grid with the injected gaps).

Prints the schedule, the fault table, the trial tally, the loss table and the PASS/FAIL lines;
exits 1 on any FAIL. Uses its own ROS_DOMAIN_ID unless one is set.
"""
from __future__ import annotations

import argparse
import bisect
import dataclasses
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 130))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

ROOT = Path(__file__).resolve().parents[1]
LABEL, OTHER = "+3", "-3"       # the payload's position and the other candidate
NS = 1_000_000_000
TRIAL_S = 8.5                    # sim seconds per collected trial (primitives.yaml), for timeouts
ESTIMATE_FAULTS = ("servo_unplug", "gap", "nan", "inference_kill")
RECORDER_FAULTS = ("recorder_kill", "disk_full")


def say(text: str) -> None:
    print(f"[bench_faults] {text}", flush=True)


# ------------------------------------------------------------------------------------ readout
def ensure_readout(cache: Path) -> Path:
    """The campaign's readout, trained once (s2l-sim generate + s2l-train) and cached."""
    from ament_index_python.packages import get_package_prefix

    model = cache / "bar60_m3p3_summary.npz"
    if model.exists():
        return model
    cache.mkdir(parents=True, exist_ok=True)
    train = cache / "train"
    if train.exists():
        shutil.rmtree(train)

    def run(pkg, exe, *args):
        cmd = [os.path.join(get_package_prefix(pkg), "lib", pkg, exe), *args]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"{exe} failed:\n{proc.stdout}\n{proc.stderr}")
    say("training the readout (60 g, o = -3/+3, 14 trials each)")
    run("s2l_tasks", "s2l-sim", "generate", "--arm", "bending", "--container", "bar", "--mass", "60",
        "--positions", OTHER, LABEL, "--trials", "14", "--seed", "2", "--out", str(train), "--no-progress")
    run("s2l_inference", "s2l-train", str(train), "--representation", "summary", "--model", str(model),
        "--report", str(model.with_suffix(".json")), "--no-progress")
    return model


# ------------------------------------------------------------------------------------ schedule
@dataclasses.dataclass
class Fault:
    """One scheduled fault and what happened when it was injected."""

    trial: int                  # campaign trial number (1-based) it is injected into
    kind: str                   # servo_unplug | gap | nan | recorder_kill | inference_kill | disk_full
    phase: str                  # a sequencer state, or "window" (SHAKE_END + the readout's delay)
    offset_s: float             # after the phase's start [s of sim time]
    params: dict                # rig_sim parameters, or {"down_s": wall s} / {"fsize": bytes}
    # filled in by the campaign
    trial_id: str = ""
    start_ns: int | None = None
    end_ns: int | None = None   # end of the fault (replug, restart, recorder recording again)
    ready_ns: int | None = None  # back in service (restarted inference_node receiving); else end_ns
    detail: str = ""
    first_sample: int | None = None
    end_sample: int | None = None
    error: str = ""

    def describe(self) -> str:
        p = ", ".join(f"{k}={v}" for k, v in self.params.items())
        return f"trial {self.trial:3d}  {self.kind:<15} at {self.phase} + {self.offset_s:.2f} s  ({p})"


def schedule(trials: int, seed: int) -> list[Fault]:
    """The campaign's faults, placed at fixed fractions of the run, offsets jittered by the seed."""
    rng = random.Random(seed)
    j = lambda lo, hi: round(rng.uniform(lo, hi), 2)  # noqa: E731
    plan = [
        (0.10, "servo_unplug", "GRASP", j(0.1, 0.4), {"fault_unplug_s": 1.5}),
        (0.17, "servo_unplug", "SHAKE", j(0.05, 0.1), {"fault_unplug_s": 1.0}),
        (0.24, "servo_unplug", "LIFT", j(0.1, 0.3), {"fault_unplug_s": 0.5}),
        (0.31, "gap", "window", j(0.3, 1.5), {"fault_gap_samples": 50}),
        (0.37, "gap", "window", j(0.3, 1.5), {"fault_gap_samples": 700}),
        (0.43, "nan", "window", j(0.3, 2.0), {"fault_nan_samples": 30, "fault_nan_channels": "gauge_m2_a"}),
        (0.49, "nan", "window", j(0.3, 2.0), {"fault_nan_samples": 400, "fault_nan_channels": ""}),
        (0.56, "recorder_kill", "window", j(0.5, 2.0), {"down_s": 1.0}),
        (0.64, "inference_kill", "SHAKE", 0.0, {"down_s": 1.0}),
        (0.72, "disk_full", "APPROACH", 0.0, {"fsize": 1_500_000}),
        (0.86, "inference_kill", "window", j(0.5, 2.0), {"down_s": 0.5}),
    ]
    faults, used = [], set()
    for frac, kind, phase, offset, params in plan:
        n = max(2, round(frac * trials))
        while n in used or n - 1 in used:
            n += 1
        used.add(n)
        faults.append(Fault(n, kind, phase, offset, dict(params)))
    return faults


# ------------------------------------------------------------------------------------ campaign
def _fields(message: str) -> dict:
    """key=value fields at the end of a rig_sim/fault answer."""
    tail = message.rsplit("; ", 1)[-1]
    return {k: int(v) if v.lstrip("-").isdigit() else v for k, v in (kv.split("=", 1) for kv in tail.split())}


def _ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


class Campaign:
    """Watches the graph from the session's node and injects the schedule's faults."""

    def __init__(self, session, faults: list[Fault], window: tuple[float, float]):
        from diagnostic_msgs.msg import DiagnosticArray
        from std_srvs.srv import Trigger

        from s2l_common.topics import DIAGNOSTICS, qos_profile
        from s2l_msgs.msg import ComEstimate, GoalEvent, SensorBlock, SimTruth, TaskState, TrialEvent

        self.s = session
        self.node = session.node
        self.faults = faults
        self.delay_ns, self.window_ns = int(window[0] * NS), int(window[1] * NS)
        self.trial_ids: list[str] = []              # in campaign order
        self.approach_ns: dict[str, int] = {}
        self.states: dict[tuple, int] = {}          # (trial id, state) -> first stamp
        self.events: list = []
        self.shake_end: dict[str, int] = {}
        self.goals: list = []
        self.truth: list = []
        self.blocks_seen = 0
        self.recorder_diag: dict = {}
        self.inference_diag: dict = {}
        self.pending: list[tuple[float, callable]] = []   # (wall deadline, action)
        self.log: list[str] = []
        sub = self.node.create_subscription
        sub(TaskState, "task/state", self.on_state, qos_profile("task/state"))
        sub(TrialEvent, "trial/events", self.on_event, qos_profile("trial/events"))
        sub(GoalEvent, "task/goals", self.goals.append, qos_profile("task/goals"))
        sub(SimTruth, "sim/truth", self.truth.append, qos_profile("sim/truth"))
        sub(DiagnosticArray, DIAGNOSTICS.name, self.on_diagnostics, qos_profile(DIAGNOSTICS.name))
        self._block_sub = sub(SensorBlock, "bending/raw", self.on_block, qos_profile("bending/raw"))
        self.estimates = session.estimates      # the session collects com/estimate
        self._ComEstimate = ComEstimate
        self.clients = {k: self.node.create_client(Trigger, f"rig_sim/fault/{k}")
                        for k in ("unplug_maestro", "drop_samples", "nan_burst")}
        self.recorder_fqn = f"{session.graph.namespace.rstrip('/')}/recorder"
        session.watch(self.tick)

    # -- inputs
    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def on_block(self, msg) -> None:
        self.blocks_seen += 1
        if self.blocks_seen == 1:   # only the first: the sim's epoch and block grid
            self.first_block = (msg.first_sample_index, _ns(msg.header.stamp))

    def on_state(self, msg) -> None:
        key = (msg.trial_id, msg.state)
        if msg.trial_id and msg.state == "APPROACH" and msg.trial_id not in self.approach_ns:
            self.trial_ids.append(msg.trial_id)
            self.approach_ns[msg.trial_id] = _ns(msg.header.stamp)
        if key not in self.states:
            self.states[key] = _ns(msg.header.stamp)

    def on_event(self, msg) -> None:
        self.events.append(msg)
        if msg.kind == msg.SHAKE_END:
            self.shake_end[msg.trial_id] = _ns(msg.header.stamp)

    def on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.endswith(": readout") and "blocks_received" in values:
                self.inference_diag = {**values, "at_ns": self.now_ns()}
            if values.get("node") == self.recorder_fqn:
                level = status.level
                self.recorder_diag = {"level": level[0] if isinstance(level, (bytes, bytearray)) else int(level),
                                      "message": status.message, **values, "at_ns": self.now_ns()}

    # -- injection
    def trial_number(self, trial_id: str) -> int:
        return self.trial_ids.index(trial_id) + 1 if trial_id in self.trial_ids else 0

    def phase_start(self, f: Fault) -> int | None:
        if f.trial > len(self.trial_ids):
            return None
        tid = self.trial_ids[f.trial - 1]
        if f.phase == "window":
            end = self.shake_end.get(tid)
            return None if end is None else end + self.delay_ns
        return self.states.get((tid, f.phase))

    def tick(self) -> None:
        if self._block_sub is not None and self.blocks_seen:
            self.node.destroy_subscription(self._block_sub)   # only the first block was needed
            self._block_sub = None
        now_wall = time.monotonic()
        for item in [p for p in self.pending if p[0] <= now_wall]:
            self.pending.remove(item)
            item[1]()
        for f in self.faults:
            if f.start_ns is not None or f.error:
                continue
            t0 = self.phase_start(f)
            if t0 is None or self.now_ns() < t0 + int(f.offset_s * NS):
                continue
            f.trial_id = self.trial_ids[f.trial - 1]
            self.inject(f)

    def inject(self, f: Fault) -> None:
        now = self.now_ns()
        say(f"inject {f.kind} into trial {f.trial} ({f.trial_id}) at {f.phase} + {f.offset_s:.2f} s")
        if f.kind in ("servo_unplug", "gap", "nan"):
            f.start_ns = now    # until rig_sim answers with the exact range
            self.set_rig_params(f)
        elif f.kind in ("recorder_kill", "inference_kill"):
            name = "recorder" if f.kind == "recorder_kill" else "inference_node"
            self.s.kill(name)
            f.start_ns = now
            f.detail = f"{name} SIGKILLed"

            def restart(f=f, name=name):
                self.s.runner.start_node(name)
                t = self.now_ns()
                f.detail += f"; restarted after {(t - f.start_ns) / NS:.2f} s (sim)"
                if name == "inference_node":
                    f.end_ns = t      # the new process exists: windows after this are its own
                    self.inference_diag = {}
                    self.wait_inference(f, since=t)
                else:
                    self.wait_recorder(f, since=t)
            self.pending.append((time.monotonic() + f.params["down_s"], restart))
        elif f.kind == "disk_full":
            code = self.s.runner.stop_node("recorder", signal.SIGINT)
            self.s.runner.start_node("recorder", limits={"RLIMIT_FSIZE": f.params["fsize"]})
            f.start_ns = now
            f.detail = f"recorder stopped (status {code}), restarted with RLIMIT_FSIZE={f.params['fsize']}"
            self.recorder_diag = {}
            self.pending.append((time.monotonic() + 0.2, lambda f=f: self.watch_disk_full(f, time.monotonic())))

    def set_rig_params(self, f: Fault) -> None:
        """Set the fault's rig_sim parameters, then (once set) call its service."""
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        from std_srvs.srv import Trigger

        service = {"servo_unplug": "unplug_maestro", "gap": "drop_samples", "nan": "nan_burst"}[f.kind]

        def call(_fut=None):
            if _fut is not None and not all(r.successful for r in _fut.result().results):
                f.error = "; ".join(r.reason for r in _fut.result().results if not r.successful)
                return
            fut = self.clients[service].call_async(Trigger.Request())
            fut.add_done_callback(lambda fu: self.on_injected(f, fu))
        if not hasattr(self, "_param_client"):
            self._param_client = self.node.create_client(SetParameters, "rig_sim/set_parameters")
        req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                                for k, v in f.params.items() if k.startswith("fault_")])
        self._param_client.call_async(req).add_done_callback(call)

    def on_injected(self, f: Fault, fut) -> None:
        res = fut.result()
        if not res.success:
            f.error = res.message
            say(f"  {f.kind} refused: {res.message}")
            return
        v = _fields(res.message)
        f.start_ns, f.end_ns = v["start_ns"], v["end_ns"]
        f.first_sample, f.end_sample = v["first_sample"], v["end_sample"]
        f.detail = res.message.rsplit("; ", 1)[0]

    def watch_disk_full(self, f: Fault, since: float) -> None:
        d = self.recorder_diag
        if d.get("level") == 2 and "writing" in d.get("message", ""):
            after = (self.now_ns() - f.start_ns) / NS
            f.detail += f"; write error after {after:.1f} s: {d['message'].split(': ', 1)[-1]}"
            say(f"  recorder reports: {d['message']}; restarting it without the limit")
            code = self.s.runner.stop_node("recorder", signal.SIGINT)
            self.s.runner.start_node("recorder")
            f.detail += f"; stopped (status {code}) and restarted without the limit"
            self.recorder_diag = {}
            self.wait_recorder(f, since=self.now_ns())
        elif time.monotonic() - since > 120:
            f.error = "the recorder never reported the write error (diagnostics) within 120 s"
        else:
            self.pending.append((time.monotonic() + 0.2, lambda: self.watch_disk_full(f, since)))

    def wait_inference(self, f: Fault, since: int) -> None:
        """The restarted inference_node is in service once it reports received blocks."""
        d = self.inference_diag
        if d.get("at_ns", 0) > since and int(d.get("blocks_received", 0)) > 0:
            f.ready_ns = d["at_ns"]
            f.detail += f"; receiving after {(f.ready_ns - f.start_ns) / NS:.1f} s (sim)"
        else:
            self.pending.append((time.monotonic() + 0.1, lambda: self.wait_inference(f, since)))

    def wait_recorder(self, f: Fault, since: int) -> None:
        """The recorder fault ends when the new recorder reports that it records again."""
        d = self.recorder_diag
        if d.get("at_ns", 0) > since and d.get("level") == 0 and d.get("clock") == "running" and d.get("path"):
            f.end_ns = d["at_ns"]
            f.detail += f"; recording again to {Path(d['path']).name}"
        else:
            self.pending.append((time.monotonic() + 0.1, lambda: self.wait_recorder(f, since)))


def run_campaign(args, readout: Path, out: Path, faults: list[Fault]):
    from s2l_inference.core import Readout
    from s2l_tasks.session import LiveSession, SessionError

    r = Readout.load(readout)
    window = (r.window.delay_s, r.window.window_s)
    overrides = {"container": "bar", "payload_mass_g": 60.0, "payload_position": LABEL, "seed": args.seed,
                 "rate_factor": args.rate_factor, "render": "off", "camera": False, "viz": False,
                 "readout": str(readout), "candidates": f"{OTHER},{LABEL}", "bag_dir": str(out / "bags"),
                 "maestro_port": str(out / "maestro")}
    t_wall = time.monotonic()
    goals = []
    with LiveSession("sim_graph", overrides, out / "logs") as session:
        c = Campaign(session, faults, window)
        c.rate_factor = args.rate_factor
        session.wait_until_recorded()
        # the campaign's own sim clock (its node's /clock may come after the recorder's)
        if not session.spin_until(lambda: c.now_ns() > 0, 30):
            raise SystemExit("the campaign's node received no /clock within 30 s")
        c.t0_ns = c.now_ns()
        stalled = 0
        while len(c.trial_ids) < args.trials:
            count = min(args.batch, args.trials - len(c.trial_ids))
            before = len(c.trial_ids)
            try:
                result = session.collect(count, "bar", 60.0, LABEL, timeout=count * TRIAL_S / args.rate_factor + 120)
            except SessionError as exc:
                say(f"goal failed: {exc}")
                goals.append(("error", str(exc)))
                if len(c.trial_ids) == before:
                    break
                continue
            goals.append((result.collected, result.message))
            say(f"trials {before + 1}..{len(c.trial_ids)}: {result.collected} collected"
                f"{'; ' + result.message if result.collected < count else ''} "
                f"({time.monotonic() - t_wall:.0f} s)")
            stalled = stalled + 1 if len(c.trial_ids) == before else 0
            if stalled >= 3:   # the trial count check below then fails
                say("three goals in a row started no trial: the graph did not return to service; stopping")
                break
        # the last windows' estimates, then what a supervisor still has pending (a restart)
        session.spin_until(lambda: not c.pending and all(f.end_ns is not None or f.error for f in faults
                                                         if f.start_ns is not None), 60)
        session.spin_for(2.0)
        c.t1_ns = c.now_ns()
        try:
            session.stop_recorder()
        except SessionError as exc:
            say(f"recorder stop failed: {exc}")
        c.wall_s = time.monotonic() - t_wall
    c.exit_codes = session.exit_codes
    return c


# ------------------------------------------------------------------------------------ judging
@dataclasses.dataclass
class TrialRow:
    number: int
    trial_id: str
    span: tuple[int, int]             # APPROACH .. window end (or abort)
    window: tuple[int, int] | None    # readout window [ns]
    aborted: str | None
    status: str | None                # first estimate's status (None: no estimate)
    label: str | None
    truth: str | None
    faults: list                      # estimate-path faults touching it
    recorder_faults: list
    estimates: int = 0


def _overlap(a, b) -> bool:
    return a is not None and b is not None and a[0] < b[1] and b[0] < a[1]


def judge(c: Campaign) -> list[TrialRow]:
    from s2l_msgs.msg import TrialEvent

    truth_t = [_ns(m.header.stamp) for m in c.truth]
    rows = []
    for k, tid in enumerate(c.trial_ids, 1):
        ev = {e.kind: e for e in c.events if e.trial_id == tid}
        aborted = ev.get(TrialEvent.ABORTED)
        shake_end = c.shake_end.get(tid)
        window = None if shake_end is None else (shake_end + c.delay_ns, shake_end + c.delay_ns + c.window_ns)
        end = window[1] if window else None
        if aborted is not None:
            end = _ns(aborted.header.stamp) if end is None else max(end, _ns(aborted.header.stamp))
        span = (c.approach_ns[tid], end if end is not None else c.t1_ns)
        ests = [e for e in c.estimates if e.trial_id == tid]
        first = ests[0] if ests else None
        truth = None
        if window is not None and c.truth:
            i = bisect.bisect_left(truth_t, (window[0] + window[1]) // 2)
            truth = c.truth[min(i, len(c.truth) - 1)].label
        touched, rec = [], []
        for f in c.faults:
            if f.start_ns is None:
                continue
            fspan = (f.start_ns, f.end_ns if f.end_ns is not None else c.t1_ns)
            if f.kind == "servo_unplug" and _overlap(span, fspan):
                touched.append(f)
            elif f.kind in ("gap", "nan") and _overlap(window, fspan):
                touched.append(f)
            elif f.kind == "inference_kill" and window is not None and _overlap((shake_end, window[1]), fspan):
                touched.append(f)
            elif f.kind in RECORDER_FAULTS and _overlap(span, fspan):
                rec.append(f)
        rows.append(TrialRow(k, tid, span, window, aborted.detail if aborted is not None else None,
                             first.status if first else None, first.label if first else None, truth,
                             touched, rec, len(ests)))
    return rows


def outcome(row: TrialRow) -> str:
    if row.aborted is not None:
        return f"ABORTED: {row.aborted}"
    if row.status is None:
        return "no estimate"
    return "ok " + row.label if row.status == "ok" else f"flagged: {row.status}"


# ------------------------------------------------------------------------------------ bags
def check_bags(bag_dir: Path, ns: str) -> list[dict]:
    """Recover every recording that needs it, then read each one back with rosbags (every
    message deserialized; kept: what the loss table needs)."""
    from ament_index_python.packages import get_package_prefix
    from rosbags.highlevel import AnyReader

    tool = os.path.join(get_package_prefix("s2l_tasks"), "lib", "s2l_tasks", "s2l-bag")
    keep = {f"{ns}/{t}" for t in ("trial/events", "com/estimate", "sim/truth", "task/goals")}
    out = []
    # a recovered bag is written beside the killed one (PATH.recovered; s2l-bag recover never
    # touches what it was given): read that one, and never list it as a recording of its own
    for folder in sorted(p for p in bag_dir.iterdir() if p.is_dir() and not p.name.endswith(".recovered")):
        row = {"bag": folder.name, "state": "closed", "valid": False, "messages": 0, "topics": {}, "error": ""}
        info = subprocess.run([tool, "info", str(folder)], capture_output=True, text=True)
        if info.returncode != 0:
            rec = subprocess.run([tool, "recover", str(folder)], capture_output=True, text=True)
            row["state"] = "recovered" if rec.returncode == 0 else "unrecoverable"
            if rec.returncode != 0:
                row["error"] = ((rec.stdout + rec.stderr).strip().splitlines() or [""])[-1]
                out.append(row)
                continue
            row["recover"] = rec.stdout.strip().splitlines()
            folder = folder.with_name(folder.name + ".recovered")
        try:
            with AnyReader([folder]) as reader:
                counts: dict[str, int] = {}
                decoded: dict[str, list] = {}
                blocks = set()
                for conn, _t, raw in reader.messages():
                    msg = reader.deserialize(raw, conn.msgtype)    # every message decodes
                    counts[conn.topic] = counts.get(conn.topic, 0) + 1
                    if conn.topic == f"{ns}/bending/raw":
                        blocks.add(msg.first_sample_index)
                    elif conn.topic in keep:
                        decoded.setdefault(conn.topic, []).append(msg)
                row.update(topics=counts, messages=sum(counts.values()), decoded=decoded, blocks=blocks)
            row["valid"] = True
        except Exception as exc:   # a bag rosbags cannot read is what this check is for
            row["error"] = f"{type(exc).__name__}: {exc}"
        out.append(row)
    return out


def losses(c: Campaign, bags: list[dict]) -> dict[str, dict]:
    """Per topic: messages the campaign knows were published in its span vs those in the bags."""
    import numpy as np

    from s2l_drivers.rig_faults import Fault as RigFault, FaultInjector

    ns = c.s.graph.namespace.rstrip("/")
    span = (c.t0_ns, c.t1_ns - 2 * NS)
    outage = [(f.start_ns, f.end_ns or c.t1_ns) for f in c.faults if f.kind in RECORDER_FAULTS and f.start_ns]

    # a SIGKILL also loses what the recorder had not flushed yet: its open chunk (flush_period_s
    # = 0.25 s of wall time) and its queue, i.e. up to ~1 s of wall time before the kill
    before = int(max(1.0, c.rate_factor) * NS)

    def in_outage(t):
        return any(a - before <= t <= b + NS // 2 for a, b in outage)

    def bag_msgs(topic):
        return [m for b in bags if b["valid"] for m in b.get("decoded", {}).get(f"{ns}/{topic}", [])]

    def table(name, expected: dict, recorded: set):
        lost = [t for key, t in expected.items() if key not in recorded]
        outside = sorted(t for t in lost if not in_outage(t))
        return {"expected": len(expected), "recorded": len(set(expected) & recorded), "lost": len(lost),
                "lost_outside": len(outside), "outside_at_s": [round((t - c.t0_ns) / NS, 2) for t in outside[:8]]}

    res = {}
    # bending/raw: the sim's block grid from the first block, with the injected gaps applied
    first_index, first_ns = c.first_block
    epoch = first_ns - first_index * 1_000_000
    lo, hi = (span[0] - epoch) // 1_000_000, (span[1] - epoch) // 1_000_000
    if not 0 <= hi - lo <= 10**8:
        raise ValueError(f"campaign span {span} does not fit the sim clock (epoch {epoch})")
    inj = FaultInjector(["x"], 20)
    inj._active = [RigFault("drop_samples", f.first_sample, f.end_sample) for f in c.faults
                   if f.kind == "gap" and f.first_sample is not None]
    expected = {}
    for start in range(first_index + ((lo - first_index) // 20 + 1) * 20, hi, 20):
        for first, _ in inj.apply(start, np.zeros((20, 1), np.float32)):
            expected[first] = epoch + first * 1_000_000
    blocks = {i for bag in bags if bag["valid"] for i in bag.get("blocks", ())}
    res["bending/raw"] = table("bending/raw", expected, blocks)
    inside = lambda t: span[0] <= t <= span[1]  # noqa: E731
    ev = {(e.trial_id, e.kind): _ns(e.header.stamp) for e in c.events if inside(_ns(e.header.stamp))}
    res["trial/events"] = table("trial/events", ev, {(e.trial_id, e.kind) for e in bag_msgs("trial/events")})
    est = {(e.trial_id, e.status, _ns(e.header.stamp)): _ns(e.header.stamp) for e in c.estimates
           if inside(_ns(e.header.stamp))}
    res["com/estimate"] = table("com/estimate", est, {(e.trial_id, e.status, _ns(e.header.stamp))
                                                      for e in bag_msgs("com/estimate")})
    tr = {_ns(m.header.stamp): _ns(m.header.stamp) for m in c.truth if inside(_ns(m.header.stamp))}
    res["sim/truth"] = table("sim/truth", tr, {_ns(m.header.stamp) for m in bag_msgs("sim/truth")})
    goals = {(bytes(g.goal_id.uuid), g.kind): _ns(g.header.stamp) for g in c.goals if inside(_ns(g.header.stamp))}
    res["task/goals"] = table("task/goals", goals, {(bytes(g.goal_id.uuid), g.kind) for g in bag_msgs("task/goals")})
    return res


# ------------------------------------------------------------------------------------ report
def report(args, c: Campaign, rows: list[TrialRow], bags: list[dict], lost: dict) -> bool:
    print("\n=== faults injected ===")
    print(f"{'#':>3} {'trial':>5} {'fault':<15} {'phase':<9} {'sim span [s from start]':<24} "
          f"{'trials touched: outcome':<60} restored")
    ok_checks = {"flagged": True, "restored": True}
    t0 = c.t0_ns
    for k, f in enumerate(c.faults, 1):
        if f.start_ns is None:
            print(f"{k:>3} {f.trial:>5} {f.kind:<15} {f.phase:<9} NOT INJECTED {f.error}")
            ok_checks["restored"] = ok_checks["flagged"] = False
            continue
        end = f.end_ns if f.end_ns is not None else c.t1_ns
        touched = [r for r in rows if f in r.faults] if f.kind in ESTIMATE_FAULTS else \
            [r for r in rows if f in r.recorder_faults]
        if f.kind in ESTIMATE_FAULTS:
            outcomes = [f"{r.number}: {outcome(r)}" for r in touched]
            if not touched:
                outcomes = ["none: the fault touched no trial's window (missed)"]
                ok_checks["flagged"] = False
            elif any(r.status == "ok" and r.aborted is None for r in touched):
                ok_checks["flagged"] = False
        else:
            outcomes = [f"{len(touched)} trial(s) during the outage: "
                        + ", ".join(sorted({outcome(r).split(':')[0] for r in touched}))]
        ready = f.ready_ns if f.ready_ns is not None else end
        # the first trial started once the fault is over that no other fault touches
        nxt = next((r for r in rows if r.span[0] >= ready and not [g for g in r.faults + r.recorder_faults
                                                                    if g is not f]), None)
        restored = nxt is not None and nxt.aborted is None and nxt.status == "ok"
        ok_checks["restored"] &= restored
        rest = f"trial {nxt.number}: {outcome(nxt)[:30]}" if nxt else "no trial after it"
        print(f"{k:>3} {f.trial:>5} {f.kind:<15} {f.phase:<9} {(f.start_ns - t0) / NS:8.2f} .. {(end - t0) / NS:8.2f}"
              f"      {'; '.join(outcomes)[:60]:<60} {'yes' if restored else 'NO'}  ({rest})")
        print(f"{'':>10}{f.detail[:150]}")
    # per-trial tally
    fault_rows = [r for r in rows if r.faults]
    clean = [r for r in rows if not r.faults]
    silently_wrong = [r for r in fault_rows if r.aborted is None and r.status == "ok"]
    aborted = [r for r in rows if r.aborted is not None]
    flagged = [r for r in rows if r.aborted is None and r.status not in (None, "ok")]
    none = [r for r in rows if r.aborted is None and r.status is None]
    clean_ok = [r for r in clean if r.aborted is None and r.status == "ok"]
    correct = [r for r in clean_ok if r.label == r.truth]
    collateral = [r for r in clean if not (r.aborted is None and r.status == "ok")]
    print("\n=== trials ===")
    print(f"trials started                                  {len(rows):5d}")
    n_ok = sum(1 for r in rows if r.aborted is None and r.status == "ok")
    print(f"  completed with an ok estimate                 {n_ok:5d}")
    print(f"  completed, estimate flagged (status not ok)   {len(flagged):5d}")
    print(f"  completed, no estimate                        {len(none):5d}")
    print(f"  aborted (reason named)                        {len(aborted):5d}")
    reasons: dict[str, int] = {}
    for r in aborted:
        key = r.aborted.split(":")[0][:70]
        reasons[key] = reasons.get(key, 0) + 1
    for key, n in sorted(reasons.items()):
        print(f"      {n:3d} x {key}")
    for r in flagged:
        print(f"      flagged trial {r.number}: {r.status[:110]}")
    print(f"trials touched by an estimate-path fault        {len(fault_rows):5d}")
    print(f"  silently wrong (ok estimate)                  {len(silently_wrong):5d}")
    print(f"clean trials                                    {len(clean):5d}")
    print(f"  decoded ok                                    {len(clean_ok):5d}")
    print(f"  ok and = truth ({LABEL})                         {len(correct):5d}  "
          f"({100 * len(correct) / max(1, len(clean_ok)):.1f} % accuracy among -3/+3)")
    print(f"  not ok (collateral of a fault or spurious)    {len(collateral):5d}"
          + ("  " + ", ".join(f"{r.number}: {outcome(r)[:60]}" for r in collateral) if collateral else ""))
    print(f"estimates re-sent for a trial (restarted node)  {sum(max(0, r.estimates - 1) for r in rows):5d}")
    print("\n=== recordings ===")
    for b in bags:
        print(f"{b['bag']:<28} {b['state']:<14} {'valid' if b['valid'] else 'INVALID':<8} {b['messages']:8d} messages"
              + (f"  {b['error']}" if b['error'] else ""))
    print(f"\n{'topic':<16} {'expected':>9} {'recorded':>9} {'lost':>6} {'lost outside recorder outages':>30}")
    for topic, v in lost.items():
        print(f"{topic:<16} {v['expected']:9d} {v['recorded']:9d} {v['lost']:6d} {v['lost_outside']:30d}"
              + (f"   at {v['outside_at_s']} s" if v["lost_outside"] else ""))
    print(f"\nwall time {c.wall_s:.0f} s for {(c.t1_ns - c.t0_ns) / NS:.0f} s of sim time "
          f"({(c.t1_ns - c.t0_ns) / NS / c.wall_s:.2f}x); exit codes {c.exit_codes}")
    checks = [
        ("trials started >= 100" if args.trials >= 100 else f"trials started >= {args.trials}",
         len(rows) >= args.trials),
        ("silently wrong == 0", not silently_wrong),
        ("every fault injected and its trial aborted or flagged", ok_checks["flagged"]),
        ("service restored after each fault (next trial ok)", ok_checks["restored"]),
        ("bags valid after recovery", bool(bags) and all(b["valid"] for b in bags)),
        ("no message lost outside the recorder's outages", all(v["lost_outside"] == 0 for v in lost.values())),
    ]
    print()
    for text, ok in checks:
        print(f"{'PASS' if ok else 'FAIL'}  {text}")
    return all(ok for _, ok in checks)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1, help="rig draw and schedule jitter")
    ap.add_argument("--rate-factor", type=float, default=3.0)
    ap.add_argument("--batch", type=int, default=10, help="trials per CollectTrials goal")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench" / "faults")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}, "
          f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}; {args.trials} trials at rate_factor {args.rate_factor:g}, "
          f"seed {args.seed}")
    readout = ensure_readout(args.out / "readout")
    run = args.out / f"seed{args.seed}"
    if run.exists():
        shutil.rmtree(run)
    run.mkdir(parents=True)
    faults = schedule(args.trials, args.seed)
    print("\n=== schedule (sim time offsets; injected when the trial reaches the phase) ===")
    for f in faults:
        print(f.describe())
    print()
    c = run_campaign(args, readout, run, faults)
    rows = judge(c)
    bags = check_bags(run / "bags", c.s.graph.namespace.rstrip("/"))
    lost = losses(c, bags)
    ok = report(args, c, rows, bags, lost)
    print(f"logs and bags: {run}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
