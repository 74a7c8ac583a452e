"""``s2l-sim``: the simulated rig's command line, with its calibration against the paper.

Every subcommand but ``calibrate`` is the rig's own (:mod:`s2l_drivers.sim.cli`: ``generate``,
``info``, ``params``, ``mjcf``, ``regrasp-table``). ``calibrate`` measures the paper's
experiments on the rig with the readout core and fits the rig to them
(:mod:`s2l_tasks.paper.calibrate`), so it needs both layers and lives here; the command names
stay what they always were.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from s2l_drivers.sim import cli as rig_cli
from s2l_drivers.sim.params import SimParamError

CALIBRATE_HELP = "calibration against the paper: Task I table, --table, --fit (s2l-sim calibrate --help)"


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``s2l-sim``: ``calibrate ...`` here, any other subcommand in the rig's command line.

    Args:
        argv: the arguments (default ``sys.argv[1:]``).

    Returns:
        The exit status; 2 with ``s2l-sim calibrate: error: ...`` for an invalid rig parameter.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["calibrate"]:
        from .paper import calibrate  # scipy, the readout core: only for this subcommand

        try:
            return calibrate.main(argv[1:])
        except SimParamError as exc:
            print(f"s2l-sim calibrate: error: {exc}", file=sys.stderr)
            return 2
    return rig_cli.main(argv, handed_off={"calibrate": CALIBRATE_HELP})


if __name__ == "__main__":
    sys.exit(main())
