"""``s2l-sim``: command line of the simulated rig.

The ``s2l-sim`` executable is installed by s2l_tasks (``s2l_tasks.sim_cli``): its ``calibrate``
subcommand fits the rig against the paper with the readout core, which this layer does not
import; every other subcommand is :func:`main` here (also ``python -m s2l_drivers.sim.cli``).

    s2l-sim generate --arm bending --container cross --mass 100 40 20 --trials 20 --seed 1 --out data/cross_bend
    s2l-sim generate --arm bending --container bar --mass 60 --positions -3 +3 --trials 14 --out data/bar_pm3
    s2l-sim info --arm camera --container cross          # modes, static tilt, channels, markers
    s2l-sim params --arm bending > my_params.yaml        # dump the parameter set (edit, --params)
    s2l-sim mjcf --arm bending --container bar > rig.xml # the generated MuJoCo model
    s2l-sim calibrate                                    # Task I: paper vs simulation table
    s2l-sim calibrate --table                            # every result of the paper (tuning seeds)
    s2l-sim calibrate --fit --write                      # joint fit -> config/sim_calibrated.yaml
    s2l-sim regrasp-table                                # side-servo angle per regrasp cell (YAML)
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from .params import ARM_VARIANTS, CONTAINERS, SimParamError, SimParams


def load_params(arm: str, path: str | None) -> SimParams:
    """The parameter set that ``--arm`` and ``--params`` select.

    Args:
        arm: the arm variant ("bending" or "camera"): its calibrated defaults when there is no
            file; with a file, the file's arm_variant must be this one (unless arm is empty).
        path: a parameter YAML file (``s2l-sim params`` output, or a dataset's sim_params.yaml,
            whose ``params`` section is read), or None.

    Returns:
        The parameter set (validated when read from a file).

    Raises:
        SimParamError: if the file is for another arm variant or holds an invalid parameter.
    """
    if path is None:
        return SimParams.default(arm)
    import yaml

    d = yaml.safe_load(Path(path).read_text()) or {}
    if "params" in d and isinstance(d["params"], dict):  # a dataset's sim_params.yaml
        d = d["params"]
    p = SimParams.from_dict(d)
    if arm and p.arm_variant != arm:
        raise SimParamError(f"--params is for the {p.arm_variant!r} arm, but --arm {arm!r} was given")
    return p.validate()


def _positions(container: str, vals):
    if not vals:
        return None
    if container == "bar":
        from .params import format_bar_label
        return [format_bar_label(v) for v in vals]
    return list(vals)


def cmd_generate(a) -> int:
    """``s2l-sim generate``: simulate a dataset's trials and write them as a new bag.

    Args:
        a: the parsed arguments (build_parser).

    Returns:
        0.

    Raises:
        SimParamError: if the output folder exists or a parameter is invalid.
    """
    from .dataset import dataset_specs, generate_bag

    p = load_params(a.arm, a.params)
    if a.window_delay is not None:
        p.timing.window_delay_s = a.window_delay
        p.timing.ringdown_s = max(p.timing.ringdown_s, p.timing.window_delay_s + p.timing.window_s)
    if a.variability is not None:
        p.variability = p.variability.scaled(a.variability)
    p.validate()
    specs = dataset_specs(p, a.container, a.mass, _positions(a.container, a.positions), a.trials,
                          grasp_cell=a.grasp_cell, radius=a.radius, order=a.order, seed=a.seed)
    out = Path(a.out)
    if out.exists():
        raise SimParamError(f"output folder {out} already exists; choose a new one")
    bar = None
    if not a.no_progress:
        from tqdm import tqdm
        bar = tqdm(total=len(specs), unit="trial", desc=f"s2l-sim {out.name}", file=sys.stderr)
    try:
        res = generate_bag(out, p, specs, seed=a.seed, progress=bar.update if bar else None,
                           nthread=a.threads, sensors=tuple(a.sensors))
    except SimParamError:
        # the rig could not be simulated (e.g. its physics diverged): the folder is this
        # command's own, new above, and holds no usable bag
        shutil.rmtree(out, ignore_errors=True)
        raise
    finally:
        if bar is not None:
            bar.close()
    print(f"wrote {res.n_trials} trials ({res.n_trials * p.timing.trial_s:.1f} s of rig time) to "
          f"{res.path} in {res.seconds:.1f} s")
    for t, n in sorted(res.counts.items()):
        print(f"  {t:24s} {n:8d} messages")
    return 0


def cmd_info(a) -> int:
    """``s2l-sim info``: print the model's size, the trial timing, the static tilt and the modes.

    Args:
        a: the parsed arguments (build_parser).

    Returns:
        0.
    """
    from .model import RigModel
    from .params import TrialSpec
    from .physics import linear_modes, rest_state

    p = load_params(a.arm, a.params)
    rig = RigModel(p, a.container)
    lab = a.position or ("coor1" if a.container == "cross" else "+4")
    spec = TrialSpec.make(a.container, a.mass, lab, grasp_cell=a.grasp_cell, params=p)
    m, d, q = rest_state(rig, spec)
    f, tau = linear_modes(rig, m, d, q)
    print(f"arm {p.arm_variant}: {p.arm.n_modules} modules, {p.n_gauges} gauges, "
          f"{p.camera.n_markers} markers; model nq={m.nq} nu={m.nu}")
    print(f"trial: {p.timing.trial_s:.3f} s = rest {p.timing.rest_s} + impulse {p.timing.impulse_s}"
          f" + ringdown {p.timing.ringdown_s} + tail {p.timing.tail_s}; window {p.timing.window_s} s"
          f" after SHAKE_END + {p.timing.window_delay_s} s")
    print(f"holding {spec.container} {spec.payload_mass_g:g} g at {spec.label} "
          f"(grasp cell {spec.grasp_cell:+g}): static tilt {rig_tilt(rig, d):.2f} deg")
    sel = f < 15
    print("modes [Hz]:      " + " ".join(f"{x:6.2f}" for x in f[sel]))
    print("decay tau [s]:   " + " ".join(f"{x:6.2f}" for x in tau[sel]))
    print("channels: " + " ".join(p.gauge_channel_names()))
    return 0


def rig_tilt(rig, d) -> float:
    """Tilt of the container's long axis [deg] in a state, positive when its +x end is lower.

    Args:
        rig: the RigModel whose sensor layout d follows.
        d: the MjData of the state, its sensors computed (mj_forward).

    Returns:
        The tilt [deg].
    """
    import math
    cx = d.sensordata[rig.layout.container_x]
    return math.degrees(math.asin(max(-1.0, min(1.0, -cx[2]))))


def cmd_params(a) -> int:
    """``s2l-sim params``: print the parameter set as YAML (what ``--params`` reads).

    Args:
        a: the parsed arguments (build_parser).

    Returns:
        0.
    """
    import yaml

    from s2l_common.plain import plain
    p = load_params(a.arm, a.params)
    sys.stdout.write(yaml.safe_dump(plain(p.to_dict()), sort_keys=False))
    return 0


def cmd_mjcf(a) -> int:
    """``s2l-sim mjcf``: print the generated MJCF model of the rig holding ``--container``.

    Args:
        a: the parsed arguments (build_parser).

    Returns:
        0.
    """
    from .model import build_mjcf
    sys.stdout.write(build_mjcf(load_params(a.arm, a.params), a.container))
    return 0


def cmd_regrasp_table(a) -> int:
    """``s2l-sim regrasp-table``: print the side-servo angle of each regrasp cell as YAML.

    Args:
        a: the parsed arguments (build_parser).

    Returns:
        0.
    """
    import yaml

    from .stepper import side_servo_table
    p = load_params(a.arm, a.params)
    table = side_servo_table(p, "bar", range(-a.cells, a.cells + 1), max_angle=a.max_angle)
    doc = {"regrasp_table": {
        "description": "side-servo angle [rad] that displaces the open gripper by n bar cells "
                       f"({p.container.bar_cell_pitch * 1000:g} mm each) along x; n < 0 bend_left, "
                       "n > 0 bend_right, the other side servo at 0; angle null = beyond max_angle (or, "
                       "displacement null too, beyond the crept arm's last rest pose)",
        "arm": p.arm_variant, "max_angle": a.max_angle,
        "cells": {n: {"servo": v["servo"], "angle": v["angle"], "displacement_m": v["x_m"]}
                  for n, v in table.items()}}}
    sys.stdout.write(yaml.safe_dump(doc, sort_keys=False))
    return 0


def build_parser(handed_off: Mapping[str, str] | None = None) -> argparse.ArgumentParser:
    """The ``s2l-sim`` argument parser.

    Args:
        handed_off: ``{subcommand: help}`` of subcommands that a higher layer runs itself
            (``calibrate``); they are listed in ``--help`` but not parsed here.

    Returns:
        The parser; each subcommand sets ``func``.
    """
    ap = argparse.ArgumentParser(prog="s2l-sim", description="shake2learn simulated rig (MuJoCo)")
    sub = ap.add_subparsers(dest="cmd", required=True)

    def common(sp, container=True):
        sp.add_argument("--arm", choices=ARM_VARIANTS, default="bending",
                        help="bending: 4 modules + 12 gauges; camera: 3 modules + 19 markers")
        if container:
            sp.add_argument("--container", choices=CONTAINERS, default="cross")
        sp.add_argument("--params",
                        help="parameter file (YAML from `s2l-sim params` or a dataset's sim_params.yaml)")

    g = sub.add_parser("generate", help="simulate trials and write a rosbag2 MCAP bag")
    common(g)
    g.add_argument("--mass", type=float, nargs="+", default=[100.0], help="payload mass(es) [g]")
    g.add_argument("--positions", nargs="+", help="cross: coor1..coor4; bar: offsets o (-4..+4); default all")
    g.add_argument("--trials", type=int, default=20, help="trials per position and mass")
    g.add_argument("--grasp-cell", type=float, default=0.0, help="bar: grasp point [cells from the centre]")
    g.add_argument("--radius", choices=("outer", "near"), default="outer", help="cross: payload radius")
    g.add_argument("--order", choices=("interleaved", "blocked", "shuffled"), default="interleaved")
    g.add_argument("--seed", type=int, default=0, help="dataset seed (trial i uses (seed, i))")
    g.add_argument("--window-delay", type=float, help="window delay after SHAKE_END [s]")
    g.add_argument("--variability", type=float, help="scale all variability (0 = ideal rig)")
    g.add_argument("--threads", type=int, help="rollout threads (default: 2)")
    g.add_argument("--sensors", nargs="+", choices=("gauges", "markers"), default=["gauges", "markers"],
                   help="streams to record (the real bending arm has only gauges, the camera arm only markers)")
    g.add_argument("--out", required=True, help="new bag folder")
    g.add_argument("--no-progress", action="store_true")
    g.set_defaults(func=cmd_generate)

    i = sub.add_parser("info", help="model summary: modes, ringdown time constants, static tilt")
    common(i)
    i.add_argument("--mass", type=float, default=60.0)
    i.add_argument("--position")
    i.add_argument("--grasp-cell", type=float, default=0.0)
    i.set_defaults(func=cmd_info)

    pp = sub.add_parser("params", help="print the parameter set as YAML")
    common(pp, container=False)
    pp.set_defaults(func=cmd_params)

    mj = sub.add_parser("mjcf", help="print the generated MJCF model")
    common(mj)
    mj.set_defaults(func=cmd_mjcf)

    r = sub.add_parser("regrasp-table", help="side-servo angle that moves the gripper n bar cells (YAML)")
    common(r, container=False)
    r.add_argument("--cells", type=int, default=4, help="tabulate n = -cells..+cells")
    r.add_argument("--max-angle", type=float, default=1.5708,
                   help="side-servo limit [rad] (config/servo_map.yaml max_angle)")
    r.set_defaults(func=cmd_regrasp_table)
    for name, text in (handed_off or {}).items():
        sub.add_parser(name, add_help=False, help=text)
    return ap


def main(argv: Sequence[str] | None = None, handed_off: Mapping[str, str] | None = None) -> int:
    """Run one ``s2l-sim`` subcommand.

    Args:
        argv: the arguments (default ``sys.argv[1:]``).
        handed_off: passed to :func:`build_parser`; the caller runs those subcommands.

    Returns:
        The exit status: 0, or 2 with ``s2l-sim: error: ...`` for an invalid parameter.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = build_parser(handed_off)
    a = ap.parse_args(argv)
    try:
        return int(a.func(a) or 0)
    except SimParamError as exc:
        print(f"s2l-sim: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
