"""s2l-demo's options, its judgement of a run (ROS-free: demo_tally with hand-made rows), the
scenario table's paper references, the training-validation print, and one short live
`s2l-demo --repeat 1` through the whole command."""
from __future__ import annotations

import json
import math
import re
import subprocess

import pytest

from s2l_tasks import demo
from s2l_tasks.demo_tally import (
    Check,
    Criterion,
    RunRow,
    bar_offset,
    judge,
    needed,
    reposition_cells,
    table_lines,
    tally,
)
from s2l_tasks.primitives import load_primitives

TASK3 = Check(regrasp=True, tilt_after_deg=21.51, tilt_band_deg=3.0, right_min=0.9, exact_min=0.8)


def row(**kw):
    base = dict(seed=1, truth="+4", decoded="+4", offset=3.8, cells_called=2, cells_moved=2.0,
                offset_after=2.0, tilt_before=42.0, tilt_after=21.0)
    return RunRow(**{**base, **kw})


# ------------------------------------------------------------------------------ options
@pytest.mark.parametrize("argv, words", [
    (["--seed", "x"], "--seed: must be an integer"),
    (["--seed", "-1"], "--seed: must be an integer"),
    (["--seed", "1.5"], "--seed: must be an integer"),
    (["--seed", str(2**31)], "--seed: must be an integer"),
    (["--repeat", "0"], "--repeat: must be a whole number"),
    (["--repeat", "ten"], "--repeat: must be a whole number"),
    (["--seed", str(2**31 - 1), "--repeat", "2"], "beyond the largest seed"),
    (["--scenario", "nope"], "invalid choice"),
])
def test_bad_options_exit_2_with_one_line(argv, words, capsys):
    with pytest.raises(SystemExit) as exc:
        demo.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("s2l-demo: error:") and words in err, err
    assert "Traceback" not in err


def test_seed_and_repeat_parse():
    scenarios = demo.load_scenarios()
    a = demo.parse_args(["--seed", "3", "--repeat", "10"], scenarios)
    assert (a.seed, a.repeat) == (3, 10)
    a = demo.parse_args([], scenarios)
    assert a.seed is None and a.repeat is None      # the scenario's seed, one run: today's demo


# ------------------------------------------------------------------------------ judgement
def test_right_regrasp_with_a_short_decode():
    v = judge(row(decoded="+3", offset=2.6), TASK3)     # +3 and +4 share the 2-cell regrasp
    assert v.right and not v.exact and v.side and v.why == []


def test_overshoot_to_the_other_side():
    v = judge(row(truth="+2", decoded="+4", cells_called=1, cells_moved=2.0, offset_after=0.0,
                  tilt_after=-8.0, tilt_before=25.0), Check(regrasp=True))
    assert not v.right and any("moved +2 cells" in w for w in v.why)
    assert any("overshoot" in w for w in v.why)
    v = judge(row(truth="+1", decoded="+4", cells_called=1, cells_moved=2.0, offset_after=-1.0,
                  tilt_after=-15.0), Check(regrasp=True))
    assert any("overshoot: COM at -1" in w for w in v.why)


def test_wrong_side():
    v = judge(row(decoded="-3", offset=-1.2, cells_moved=-2.0, offset_after=6.0, tilt_after=47.0), TASK3)
    assert not v.right and v.side is False
    assert any("moved -2 cells, +4 calls for +2" in w for w in v.why)
    assert any("tilt after 47.0" in w for w in v.why)


def test_tilt_out_of_band_and_nan_tilt():
    assert not judge(row(tilt_after=17.9), TASK3).right
    assert judge(row(tilt_after=18.6), TASK3).right
    assert not judge(row(tilt_after=math.nan), TASK3).right
    assert judge(row(tilt_after=10.0), Check(regrasp=True)).right     # no paper tilt: no band


def test_too_few_cells_is_wrong_even_when_the_tilt_drops():
    v = judge(row(decoded="+2", cells_moved=1.0, offset_after=3.0, tilt_after=31.0), TASK3)
    assert not v.right and any("moved +1 cells" in w for w in v.why)


def test_failed_run_and_the_cross():
    assert judge(row(error="run failed: timeout"), TASK3).why == ["run failed: timeout"]
    cross = Check(regrasp=False)
    assert judge(RunRow(seed=1, truth="coor2", decoded="coor2"), cross).right
    v = judge(RunRow(seed=1, truth="coor2", decoded="coor3"), cross)
    assert not v.right and v.side is None and v.why == ["decoded coor3, truth coor2"]


def test_tally_counts_and_the_claim():
    rows = [row(seed=s) for s in range(1, 9)] + [row(seed=9, decoded="+3"), row(seed=10, tilt_after=30.0)]
    verdicts, crit = tally(rows, TASK3)
    right, exact = crit
    assert (right.got, right.need, right.required, right.ok) == (9, 9, True, True)
    assert (exact.got, exact.need, exact.required, exact.ok) == (9, 8, False, True)
    assert "regrasp right in 9/10 (claim: >= 9 of 10): holds" == right.line()
    rows[0] = row(seed=1, cells_moved=1.0, offset_after=3.0)
    assert not tally(rows, TASK3)[1][0].ok
    lines = table_lines(rows, tally(rows, TASK3)[0], TASK3)
    assert len(lines) == 11 and "WRONG: moved +1 cells" in lines[1] and lines[2].endswith("right")
    assert lines[0].split()[4:6] == ["stepped", "shake"] and lines[1].split()[4:6] == ["-", "-"]   # not measured
    rows[0] = row(seed=1, shake_out_ms=90.0, stepped_offset=4.52)
    assert table_lines(rows, tally(rows, TASK3)[0], TASK3)[1].split()[4:7] == ["+4.52", "90", "ms"]


def test_needed_runs():
    assert [needed(0.9, n) for n in (1, 3, 10, 20)] == [1, 3, 9, 18]
    assert needed(0.8, 10) == 8 and Criterion("x", 8, 10, 8, False).line().endswith("met")


def test_reposition_cells_from_the_primitives_file():
    table = {-2: -1.38, -1: -0.70, 0: 0.0, 1: 0.70, 2: 1.38}      # a regrasp table, signed angles
    cells = reposition_cells({l: p.final({}) for l, p in load_primitives().reposition.items()}, table)
    assert [cells[bar] for bar in ("-4", "-3", "-2", "-1", "0", "+1", "+2", "+3", "+4")] == \
        [-2, -2, -1, -1, 0, 1, 1, 2, 2]
    assert cells["coor1"] == 0
    assert bar_offset("+4") == 4 and bar_offset("0") == 0 and bar_offset("coor2") is None


# ------------------------------------------------------------------------------ scenarios
def test_every_scenario_has_its_paper_reference_and_check():
    scenarios = demo.load_scenarios()
    assert {"task3", "task3_left", "bar_plus2", "cross_100g"} <= set(scenarios)
    for name, sc in scenarios.items():
        paper = sc["paper"]
        assert paper["task"] and paper["decoded"], name
        check = Check.from_scenario(sc)
        assert 0 < check.right_min <= 1, name
        line = demo.paper_line(sc)
        assert "nan" not in line.lower(), (name, line)
        if check.tilt_after_deg is not None:   # the tilt leans toward the payload's side
            o = bar_offset(sc["rig"]["payload_position"])
            assert o and all(math.copysign(1, t) == math.copysign(1, o) for t in paper["tilt_deg"]), name
    assert Check.from_scenario(scenarios["task3"]) == TASK3
    assert "43.15 deg -> 21.51 deg" in demo.paper_line(scenarios["task3"])
    assert Check.from_scenario(scenarios["bar_plus2"]).tilt_after_deg is None
    assert "78/80" in demo.paper_line(scenarios["cross_100g"])
    assert not Check.from_scenario(scenarios["cross_100g"]).regrasp
    assert "tilt" not in demo.paper_line(scenarios["cross_100g"])


def test_training_validation_over_the_training_candidates():
    from s2l_inference.core import bar_scheme

    trials = [{"label": "-3", "output": [-2.0, 0.1]}, {"label": "-3", "output": [0.4, 0.0]},
              {"label": "+3", "output": [1.2, 0.0]}, {"label": "+3", "output": [3.4, -0.2]}]
    report = {"parameters": {"scheme": bar_scheme().to_dict()},
              "validation": {"protocol": "leave_one_out", "trials": trials}}
    v = demo.training_validation(report, ["-3", "+3"])
    assert (v["side"], v["cell"], v["n"], v["candidates"]) == (3, 3, 4, ["-3", "+3"])
    report["validation"]["trials"][2]["output"] = [-0.1, 0.0]
    assert demo.training_validation(json.loads(json.dumps(report)), ["-3", "+3"])["side"] == 2


# ------------------------------------------------------------------------------ live, short
@pytest.mark.ros
def test_repeat_once_prints_the_tally(tmp_path):
    """The whole command: training, its validation line, one live run (2x real time), the tally.
    The verdict itself is the simulator's business; this checks the command reports it."""
    from ros_harness import executable_path

    proc = subprocess.run([executable_path("s2l_tasks", "s2l-demo"), "--repeat", "1", "--seed", "7",
                           "--rate-factor", "2", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=150)
    out = proc.stdout
    assert proc.returncode in (0, 1), f"{out}\n{proc.stderr}"
    assert "decoded among the training candidates -3, +3): side right" in out, out
    assert "tally: scenario 'task3', 1 runs" in out and "regrasp right in " in out, out
    assert "paper: Task III" in out and "43.15 deg -> 21.51 deg" in out, out
    # the impulse the rig received, from rig_sim's diagnostics in the recording, and the same rig
    # draw stepped without ROS beside the live output: the board times the impulse, so the host
    # leaves the live run its twin (to a few tenths of a cell even at 2x real time here)
    run_line = next(line for line in out.splitlines() if line.strip().startswith("7  +4"))
    live, stepped, shake = re.search(r"\+4\s+\S+\s+([+-]\d+\.\d+)\s+([+-]\d+\.\d+)\s+(\d+) ms\s", run_line).groups()
    assert abs(float(live) - float(stepped)) < 0.5, run_line
    assert 55 <= int(shake) <= 85, run_line
    assert ("check passed" in out) == (proc.returncode == 0), out
