"""The demo's judgement (ROS-free): was a live run's regrasp the one the true COM calls for, and
does a series of runs (`s2l-demo --repeat K`, `make demo-check`) hold the scenario's claim?

A run is judged by what the robot did, not by the decoded label alone (issue 10, item 4):

* bar: the gripper moved the number of cells, toward the side, that the reposition primitive of
  the TRUE offset moves (`reposition_cells`: config/primitives.yaml through the rig's regrasp
  table); the bar does not hang to the other side afterwards (no overshoot); and, when the paper
  reports the tilt after the regrasp, the settled tilt lands within the band around it;
* cross (no regrasp along the cross): the decoded coordinate is the true one.

The scenario's `paper` and `check` entries (config/scenarios.yaml) give the reference and the
thresholds; `Check.from_scenario` reads them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


def bar_offset(label: str) -> int | None:
    """The integer bar offset of a label ("+4" -> 4, "0" -> 0); None for any other label."""
    text = str(label).strip()
    return int(text) if text.lstrip("+-").isdigit() else None


def _sign(x: float) -> int:
    return (x > 0) - (x < 0)


def reposition_cells(reposition: dict, table: dict) -> dict:
    """{label: cells} that each reposition primitive moves the gripper (signed, + toward +x).

    `reposition` maps an inferred label to its final side-servo angles {"bend_left": rad,
    "bend_right": rad} (Primitive.final); `table` is the rig's regrasp table {n: signed angle}
    (bend_right positive, bend_left negative; n = 0 at 0 rad). Each primitive gets the n whose
    angle is nearest its signed bend (bend_right - bend_left)."""
    if not table:
        raise ValueError("the regrasp table is empty; `s2l-sim regrasp-table` gives it")
    out = {}
    for label, final in reposition.items():
        bend = float(final.get("bend_right", 0.0)) - float(final.get("bend_left", 0.0))
        out[label] = min(table, key=lambda n: (abs(table[n] - bend), abs(n)))
    return out


@dataclass(frozen=True)
class Check:
    """What a scenario's runs are judged against (scenarios.yaml `paper` + `check`)."""
    regrasp: bool                          # bar: judge the regrasp; cross: judge the decoded label
    tilt_after_deg: float | None = None    # the paper's tilt after the regrasp (None: no reference)
    tilt_band_deg: float = 3.0
    right_min: float = 0.9                 # the claim: fraction of runs judged right (exit status)
    exact_min: float | None = None         # a target: fraction decoded exactly the truth (reported)

    @classmethod
    def from_scenario(cls, scenario: dict) -> Check:
        paper, check = scenario.get("paper") or {}, scenario.get("check") or {}
        tilts = paper.get("tilt_deg")
        exact = check.get("exact_min")
        return cls(regrasp=scenario["rig"]["container"] == "bar",
                   tilt_after_deg=float(tilts[1]) if tilts else None,
                   tilt_band_deg=float(check.get("tilt_band_deg", 3.0)),
                   right_min=float(check.get("right_min", 0.9)),
                   exact_min=float(exact) if exact is not None else None)


@dataclass
class RunRow:
    """One live run, as measured (rig truth from /s2l/sim/truth, the Regrasp result)."""
    seed: int
    truth: str                            # the hidden payload's label at the first grasp
    decoded: str = ""                     # the inferred label ("" when the run gave none)
    offset: float = math.nan              # readout output ybar[0] [cells] (NaN for the cross)
    cells_called: int | None = None       # cells the TRUE offset's reposition moves (bar)
    cells_moved: float | None = None      # grasp-cell change the rig measured (bar)
    offset_after: float | None = None     # payload offset from the new grasp (rig truth, bar)
    tilt_before: float = math.nan         # settled tilt after the first lift [deg]
    tilt_after: float = math.nan          # settled tilt after the regrasp's lift [deg]
    shake_out_ms: float = math.nan        # how long the rig's shake command stayed out (primitive: 70)
    stepped_offset: float = math.nan      # ybar[0] of the same rig draw stepped without ROS (bar)
    error: str = ""                       # why the run did not finish (then it is not right)
    bag: str = ""


@dataclass
class Verdict:
    right: bool                            # the regrasp (cross: the decoded label) was right
    exact: bool                            # decoded exactly the truth
    side: bool | None                      # decoded the right side (bar), None for the cross
    why: list = field(default_factory=list)  # what was wrong, one short phrase each


def judge(row: RunRow, check: Check) -> Verdict:
    """The verdict on one run (see the module docstring)."""
    exact = bool(row.decoded) and row.decoded == row.truth
    truth_o, dec_o = bar_offset(row.truth), bar_offset(row.decoded)
    side = None if truth_o is None else (dec_o is not None and _sign(dec_o) == _sign(truth_o))
    if row.error:
        return Verdict(False, exact, side, [row.error])
    why = []
    if not check.regrasp:
        if not exact:
            why.append(f"decoded {row.decoded or 'nothing'}, truth {row.truth}")
        return Verdict(not why, exact, side, why)
    if row.cells_called is None or row.cells_moved is None or row.offset_after is None or truth_o is None:
        return Verdict(False, exact, side, ["no rig truth for the regrasp"])
    if round(row.cells_moved) != row.cells_called:
        why.append(f"moved {row.cells_moved:+g} cells, {row.truth} calls for {row.cells_called:+d}")
    if _sign(row.offset_after) == -_sign(truth_o) != 0:
        why.append(f"overshoot: COM at {row.offset_after:+g} from the new grasp")
    elif _sign(row.tilt_after) == -_sign(row.tilt_before) != 0 and abs(row.tilt_after) > check.tilt_band_deg:
        why.append(f"overshoot: tilt {row.tilt_before:+.1f} -> {row.tilt_after:+.1f} deg")
    if check.tilt_after_deg is not None:
        if not abs(row.tilt_after - check.tilt_after_deg) <= check.tilt_band_deg:   # NaN fails too
            why.append(f"tilt after {row.tilt_after:.1f} deg not within {check.tilt_after_deg:g} "
                       f"+- {check.tilt_band_deg:g}")
    return Verdict(not why, exact, side, why)


def needed(fraction: float, n: int) -> int:
    """Runs of n that a fraction asks for (0.9 of 10 -> 9, of 3 -> 3)."""
    return math.ceil(fraction * n - 1e-9)


@dataclass
class Criterion:
    name: str
    got: int
    total: int
    need: int
    required: bool          # True: the claim (decides the exit status); False: a target

    @property
    def ok(self) -> bool:
        return self.got >= self.need

    def line(self) -> str:
        kind = "claim" if self.required else "target"
        state = ("holds" if self.required else "met") if self.ok else ("FAILS" if self.required else "missed")
        return f"{self.name} in {self.got}/{self.total} ({kind}: >= {self.need} of {self.total}): {state}"


def tally(rows: list, check: Check) -> tuple[list, list]:
    """(verdicts, criteria) of a series of runs of one scenario."""
    verdicts = [judge(r, check) for r in rows]
    n = len(rows)
    truth = rows[0].truth if rows else "?"
    right_name = "regrasp right" if check.regrasp else f"decoded {truth} (the truth)"
    criteria = [Criterion(right_name, sum(v.right for v in verdicts), n, needed(check.right_min, n), True)]
    if check.exact_min is not None and check.regrasp:
        criteria.append(Criterion(f"decoded exactly {truth}", sum(v.exact for v in verdicts), n,
                                  needed(check.exact_min, n), False))
    return verdicts, criteria


def _f(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def table_lines(rows: list, verdicts: list, check: Check) -> list:
    """The tally table, one line per run: stepped = ybar of the same rig draw stepped without
    ROS (s2l_tasks.stepped_twin; what the live run gives when the host adds nothing), shake = how
    long the rig's shake servo command stayed out of its rest (the board script's 70 ms and the
    rig's servo scatter; a longer one decodes higher: docs/simulation.md), moved = grasp cells the
    rig measured, called = what the true offset calls for, o now = the payload's offset from the
    new grasp."""
    head = f"{'seed':>6}  {'truth':<6} {'decoded':<8} {'ybar':>6} {'stepped':>7}  {'shake':>6}"
    if check.regrasp:
        head += f"  {'moved (called)':<14} {'o now':>5}  {'tilt before -> after':<22}"
    head += "  verdict"
    lines = [head]
    for r, v in zip(rows, verdicts):
        shake = f"{_f(r.shake_out_ms, '.0f')} ms" if math.isfinite(r.shake_out_ms) else "-"
        line = (f"{r.seed:>6}  {r.truth:<6} {r.decoded or '-':<8} {_f(r.offset, '+6.2f'):>6} "
                f"{_f(r.stepped_offset, '+7.2f'):>7}  {shake:>6}")
        if check.regrasp:
            moved = f"{_f(r.cells_moved, '+g')} ({_f(r.cells_called, '+d')})"
            tilt = f"{_f(r.tilt_before, '6.2f')} -> {_f(r.tilt_after, '6.2f')} deg"
            line += f"  {moved:<14} {_f(r.offset_after, '+g'):>5}  {tilt:<22}"
        line += "  " + ("right" if v.right else "WRONG: " + "; ".join(v.why))
        lines.append(line)
    return lines
