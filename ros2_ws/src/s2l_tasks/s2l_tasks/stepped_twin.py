"""The live graph's trial in one process, without ROS: the demo's run stepped as its twin.

A live run of the simulated rig (rig_sim + servo_driver + sequencer_node over DDS) and this twin
take the same rig draw (rig_sim's ``seed``) through the same code: the real Sequencer (ticked at
50 Hz) sends the primitives' trajectories stamped MOTION_LEAD_S ahead; servo_driver's
TrajectoryPlayer samples them at its 100 Hz control rate and the servo map turns angles into
quarter-microsecond pulses, which rig_sim picks up every clock_period_ms (5 ms) and feeds to
RigSim.set_targets. The shake trajectory matches the board script's shake_impulse
(s2l_drivers.maestro_script), so it is handed to the board as it arrives, with the wait to its
stamped start, and RigSim.start_impulse plays it from that start with the script's amplitude and
outward phase, and the board keeps the shake servo until the script has quit and the host's
command is back where it left it: what servo_driver and rig_sim do. What the twin leaves out is
the host: DDS delivery (ARRIVE_S), the processes' scheduling and the sim clock running on while
they wait. So a live window that decodes unlike its twin measures what the host did to it
(``s2l-demo`` prints both; docs/simulation.md, "Live and generated trials").

Example::

    twin = stepped_trial(load_params("bending", None), "bar", 60.0, "+4", seed=7)
    twin.window.shape     # (3000, 12): the readout window from SHAKE_END
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from s2l_drivers.maestro_script import IMPULSE_SUBROUTINE, load_script, shake_pulse, trajectory_matches
from s2l_drivers.servo_bus import TrajectoryPlayer
from s2l_drivers.servo_map import load_servo_map
from s2l_drivers.sim.params import SimParams
from s2l_drivers.sim.stepper import RigSim
from s2l_drivers.sim.variability import TrialDraws

from .primitives import load_primitives
from .sequencer import PublishEvent, SendMotion, Sequencer

PICKUP_MS = 5          # rig_sim clock_period_ms
CONTROL_S = 0.01       # servo_driver control_rate_hz = 100
TICK_S = 0.02          # sequencer_node tick_rate_hz = 50
ARRIVE_S = 0.002       # DDS delivery of a trajectory
WINDOW_S = 3.0         # the readout window from SHAKE_END


@dataclass
class SteppedTrial:
    window: np.ndarray     #: (3000, n_gauges) gauge samples [V] from SHAKE_END
    events: dict           #: trial event kind -> sim time [s] (SHAKE_START, SHAKE_END, ...)
    shake: np.ndarray      #: (n, 2) sim time [s], shake servo angle [rad] every pick-up
    offset: np.ndarray     #: the grasp's per-channel bridge offsets [V]
    draws: TrialDraws      #: the grasp's draws (servo latency, outward phase, gain, ...)


def stepped_trial(params: SimParams, container: str, mass_g: float, label: str, seed: int) -> SteppedTrial:
    """The first trial of a Regrasp goal (STANDBY .. the window's end) on rig draw ``seed``.

    Args:
        params: the simulated rig (rig_sim's: ``load_params(arm, sim_params)``).
        container: "bar" or "cross".
        mass_g: the hidden payload's mass [g].
        label: its position (rig_sim's payload_position).
        seed: rig_sim's seed (its draws of the grasp, the impulse and the sensors).

    Returns:
        The window and what led to it.

    Raises:
        ValueError: the board script's shake_impulse is not a pulse on the shake servo (rig_sim
            would play it as the board's channel, which the twin does not model).
    """
    servos = load_servo_map()
    impulse = load_script().subroutine(IMPULSE_SUBROUTINE)
    pulse = shake_pulse(impulse, servos["shake"])
    if pulse is None:
        raise ValueError(f"the board script's {IMPULSE_SUBROUTINE} is not a pulse on the shake servo")
    amplitude, out_s = pulse
    final_q = impulse.events[-1].quarter_us
    rng = np.random.default_rng(seed + 991)   # the phases of the sequencer's and driver's timers
    sim = RigSim(params, container, seed=seed)
    sim.set_object(mass_g, label)
    seq = Sequencer(load_primitives())
    player = TrajectoryPlayer()
    commanded = {n: s.us_to_angle(s.neutral_us) for n, s in servos.items()}
    pulses = {n: s.neutral_us for n, s in servos.items()}
    t_seq, t_ctl = 0.5 + rng.uniform(0, TICK_S), rng.uniform(0, CONTROL_S)
    inbox, events, chunks, shake = [], {}, [], []
    board_start = board_until = None
    started = False
    try:
        while "SHAKE_END" not in events or sim.time_s < events["SHAKE_END"] + WINDOW_S + 0.05:
            t = sim.time_s
            while t_seq <= t:
                actions = seq.tick(t_seq) if started else seq.start_regrasp(t_seq, "twin")
                started = True
                for a in actions:
                    if isinstance(a, SendMotion):
                        inbox.append((t_seq + ARRIVE_S, a))
                    elif isinstance(a, PublishEvent):
                        events.setdefault(a.kind, a.stamp)
                t_seq += TICK_S
            while t_ctl <= t:
                for item in [x for x in inbox if x[0] <= t_ctl]:
                    a = item[1]
                    names, times, points = list(a.names), list(a.times), [list(p) for p in a.points]
                    if trajectory_matches(impulse, servos, names, times, points, commanded):
                        board_start = a.start   # the board waits to the stamped start
                    player.load(names, times, points, a.start, commanded)
                    inbox.remove(item)
                for name, angle in (player.sample(t_ctl) or {}).items():
                    us, _ = servos[name].angle_to_us(angle)   # as ServoBus.set_angles, then send()
                    commanded[name] = servos[name].us_to_angle(us)
                    pulses[name] = servos[name].quarter_us(angle) / 4.0
                t_ctl += CONTROL_S
            if board_start is not None:   # the board's script was started; rig_sim plays it
                sim.start_impulse(amplitude_rad=amplitude, out_s=out_s, start_s=board_start)
                board_start, board_until = None, board_start + out_s
            # the board has the shake until its script has quit and the host's command is back at
            # what the script left it at (servo_driver releases it only then)
            on_board = sim.impulse_active or (board_until is not None and (
                t < board_until or servos["shake"].quarter_us(commanded["shake"]) != final_q))
            if not on_board:
                board_until = None
            sim.set_targets(**{n: servos[n].us_to_angle(pulses[n]) for n in servos if not (on_board and n == "shake")})
            out = sim.step(PICKUP_MS)
            chunks.append(out.gauges)
            shake.append((sim.time_s, float(sim.servo[0])))
        offset = sim.draws.gauge_offset.copy()
        draws = sim.draws
    finally:
        sim.close()
    g = np.concatenate(chunks)
    w0 = int(math.ceil(events["SHAKE_END"] / sim.dt - 1e-9))
    n = int(round(WINDOW_S / sim.dt))
    return SteppedTrial(g[w0:w0 + n].astype(float), events, np.array(shake), offset, draws)
