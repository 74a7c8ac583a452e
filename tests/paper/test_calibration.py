"""The joint calibration of the simulated rig: the physical elements it fits, the target table it
fits against, the calibrated default parameter file and the resumable fit itself."""

from __future__ import annotations

import json

import numpy as np
import pytest

from s2l_drivers.sim import params as params_mod
from s2l_drivers.sim.model import RigModel
from s2l_drivers.sim.params import SimParamError, SimParams, TrialSpec
from s2l_drivers.sim.physics import rest_state
from s2l_drivers.sim.variability import build_draws, trial_draws
from s2l_tasks.paper import calibrate
from s2l_tasks.paper.targets import ROWS, fig6b_shape, mean_metrics, table, total_loss


# ----------------------------------------------------------------------- physical elements
def test_grasp_scatter_is_the_containers_own():
    """The cross (no grasp adapters) and the bar (adapters) draw the same random numbers; only
    the scatter of the grasp point differs, so every other draw of a trial is unchanged."""
    p = SimParams.default("bending")
    p.variability.grasp_position_jitter = 0.001
    p.variability.cross_grasp_position_jitter = 0.006
    b = build_draws(p)
    bar, cross = trial_draws(p, b, 3, 7, "bar"), trial_draws(p, b, 3, 7, "cross")
    np.testing.assert_allclose(np.array(cross.grasp_offset), 6.0 * np.array(bar.grasp_offset), rtol=1e-12)
    np.testing.assert_array_equal(bar.gauge_offset, cross.gauge_offset)
    assert bar.yaw_rad == cross.yaw_rad and bar.noise_seed == cross.noise_seed
    offsets = np.array([trial_draws(p, b, 3, i, "cross").grasp_offset for i in range(400)])
    assert offsets.std(axis=0) == pytest.approx([0.006, 0.006], rel=0.15)


def test_off_centre_grasp_on_the_cross_mimics_a_payload_on_the_other_side():
    """A grasp 8 mm toward coor1 puts the cross's own mass on the coor3 side of the fingers: the
    arm bends like it does for a payload at coor3 (the signal path sees only mass and geometry).
    For a light payload that confusion is large, for a heavy one small: lighter is harder."""
    p = SimParams.default("bending")
    rig = RigModel(p, "cross")

    def bend(spec, **kw):
        _, _, q = rest_state(rig, spec, **kw)
        _, _, q0 = rest_state(rig, TrialSpec.make("cross", 0, "coor1"))
        return (q - q0)[rig.module_qpos][:, :2].ravel()   # bending only

    offset = bend(TrialSpec.make("cross", 0, "coor1"), grasp_offset=(0.008, 0.0))
    toward3 = bend(TrialSpec.make("cross", 20, "coor3"))
    cos = offset @ toward3 / np.linalg.norm(offset) / np.linalg.norm(toward3)
    assert cos > 0.95, cos
    # the offset's moment (container mass x 8 mm) against the payload's (m x 60 mm)
    ratio_20 = np.linalg.norm(offset) / np.linalg.norm(toward3)
    ratio_100 = np.linalg.norm(offset) / np.linalg.norm(bend(TrialSpec.make("cross", 100, "coor3")))
    assert ratio_100 < 0.5 * ratio_20


# ----------------------------------------------------------------------- calibrated defaults
def test_calibrated_file_is_applied_by_default_only(monkeypatch, tmp_path):
    f = tmp_path / "sim_calibrated.yaml"
    f.write_text("arm: {creep_fraction: 1.25}\nvariability: {gauge_offset_v: 0.123}\n")
    monkeypatch.setattr(params_mod, "calibrated_file", lambda: f)
    monkeypatch.setattr(params_mod, "_OVERLAY", None)
    p = SimParams.default("camera")
    assert p.arm.creep_fraction == 1.25 and p.variability.gauge_offset_v == 0.123
    assert p.arm.n_modules == 3   # the arm variant still decides the modules
    raw = SimParams.default("camera", calibrated=False)
    assert raw.arm.creep_fraction == params_mod.ArmParams().creep_fraction
    assert p.copy().to_dict() == p.to_dict()   # copies do not re-apply the overlay


@pytest.mark.parametrize("text, why", [("arm: 3\n", "mapping"), ("arm: {no_such: 1}\n", "unknown parameter")])
def test_malformed_calibrated_file_is_a_clear_error(monkeypatch, tmp_path, text, why):
    f = tmp_path / "sim_calibrated.yaml"
    f.write_text(text)
    monkeypatch.setattr(params_mod, "calibrated_file", lambda: f)
    monkeypatch.setattr(params_mod, "_OVERLAY", None)
    with pytest.raises(SimParamError, match=why):
        SimParams.default("bending")
    monkeypatch.setattr(params_mod, "_OVERLAY", None)


def test_the_shipped_calibrated_file_reproduces_the_paper_tilt():
    """The installed defaults are the calibrated ones, with the Task III tilt re-tuned."""
    assert params_mod.calibrated_file().exists()
    t1, t2 = calibrate.static_tilts(SimParams.default("bending"))
    assert t1 == pytest.approx(43.15, abs=0.3) and t2 == pytest.approx(21.51, abs=0.3)


# ----------------------------------------------------------------------- the target table
def _metrics(**kw):
    m = {f"t1_bending_{g}": v for g, v in zip((100, 40, 20), (78 / 80, 68 / 80, 54 / 80))}
    m.update({f"t1_camera_{g}": v for g, v in zip((100, 40, 20), (44 / 48, 44 / 48, 41 / 48))})
    m.update({f"A_{s}_{g}": a for s in ("bending", "camera") for g, a in zip((100, 40, 20), (3.0, 2.0, 1.0))})
    m.update(t2_pm2_raw=6, t2_pm2_summary=11, t2_pm3_raw=6, t2_pm3_summary=10, t2_interp_raw=14,
             t2_interp_summary=22, t3_ybar=3.9, t3_heavy=10, t3_exact=9, f6a_exact=0.6, f6a_sigma=0.2,
             f6b_windows=[0.5, 1.0, 2.0, 3.0, 4.0], f6b_acc=[0.6, 0.7, 0.8, 0.9, 0.85],
             tilt_first=43.1, tilt_second=21.6)
    m.update(kw)
    return m


def test_the_papers_own_numbers_meet_every_row():
    m = _metrics()
    assert total_loss(m) == 0.0 and all(r.met(m) for r in ROWS)
    assert "| NO |" not in table(m)


@pytest.mark.parametrize("change, row", [
    ({"t1_bending_20": 40 / 80}, "Task I raw, bending"),
    ({"t1_bending_40": 79 / 80, "t1_bending_100": 78 / 80}, "Task I raw, bending"),   # lighter not harder
    ({"A_camera_20": 2.5}, "A_m"),
    ({"t2_pm2_raw": 11}, "Task II +-2"),                 # summary not better than raw
    ({"t2_pm3_summary": 8}, "Task II +-3"),
    ({"t3_exact": 7}, "Task III"),
    ({"t3_ybar": 3.5}, "Task III"),
    ({"f6a_sigma": 0.5}, "Fig. 6A"),
    ({"f6b_acc": [0.9, 0.85, 0.8, 0.9, 0.85]}, "Fig. 6B"),   # short windows as good as the best
    ({"f6b_acc": [0.6, 0.7, 0.95, 0.9, 0.85]}, "Fig. 6B"),   # best at 2 s
    ({"tilt_second": 25.0}, "tilt"),
])
def test_each_row_fails_when_its_target_is_missed(change, row):
    m = _metrics(**change)
    failed = [r.name for r in ROWS if not r.met(m)]
    assert len(failed) == 1 and failed[0].startswith(row), failed
    assert total_loss(m) > 0


def test_fig6b_shape_and_means_over_seed_sets():
    assert fig6b_shape([0.5, 1.0, 3.0], [0.5, 0.6, 0.8]) == pytest.approx((3.0, 0.2))
    mean = mean_metrics([{"a": 1.0, "c": [1.0, 2.0]}, {"a": 3.0, "c": [3.0, 4.0]}])
    assert mean["a"] == 2.0 and list(mean["c"]) == [2.0, 3.0]


# ----------------------------------------------------------------------- the fit
def test_fit_records_every_candidate_resumes_and_writes_the_defaults(monkeypatch, tmp_path):
    """A smoke test of the optimizer, the record and the parameter file, with the expensive
    simulation replaced by a cheap function of the candidate (the fit machinery is real)."""
    calls = []

    def fake_table(pb, pc, seed_sets, progress=None):
        calls.append(pb.variability.gauge_offset_v)
        off = pb.variability.gauge_offset_v
        return [_metrics(t1_bending_20=0.675 - abs(off - 0.2))] * len(seed_sets)

    monkeypatch.setattr(calibrate, "table_metrics", fake_table)
    start = [(lo + hi) / 2 for _n, lo, hi in calibrate.FIT_PARAMETERS]
    rec = tmp_path / "record.jsonl"
    best = calibrate.fit(start, [1], budget=4, record_path=rec, file=open("/dev/null", "w"))
    lines = rec.read_text().splitlines()
    assert len(lines) == len(calls) >= 2 and best["loss"] == min(json.loads(x)["loss"] for x in lines)
    n = len(calls)
    again = calibrate.fit(start, [1], budget=4, record_path=rec, file=open("/dev/null", "w"))
    assert len(calls) == n and again["values"] == best["values"]   # replayed from the record
    out = tmp_path / "sim_calibrated.yaml"
    calibrate.write_calibrated(best, out, "s2l-sim calibrate --fit")
    monkeypatch.setattr(params_mod, "calibrated_file", lambda: out)
    monkeypatch.setattr(params_mod, "_OVERLAY", None)
    p = SimParams.default("bending")
    monkeypatch.setattr(params_mod, "_OVERLAY", None)
    assert p.variability.gauge_offset_v == pytest.approx(best["values"][0], rel=1e-5)
    assert p.arm.grasp_pitch_stiffness == pytest.approx(best["grasp_pitch_stiffness"], rel=1e-5)
    assert out.read_text().startswith("# Calibrated defaults")


def test_a_record_from_another_rig_is_not_replayed(monkeypatch, tmp_path):
    """Candidates measured on other physics (another MJCF or other defaults) stay in the file but
    are measured again: a record is only a cache for the rig that wrote it."""
    calls = []

    def fake_table(pb, pc, seed_sets, progress=None):
        calls.append(1)
        return [_metrics()] * len(seed_sets)

    monkeypatch.setattr(calibrate, "table_metrics", fake_table)
    start = [(lo + hi) / 2 for _n, lo, hi in calibrate.FIT_PARAMETERS]
    rec = tmp_path / "record.jsonl"
    calibrate.fit(start, [1], budget=2, record_path=rec, file=open("/dev/null", "w"))
    n = len(calls)
    rows = [json.loads(x) for x in rec.read_text().splitlines()]
    assert n >= 1 and all(r["rig"] == calibrate.rig_fingerprint() for r in rows)
    rec.write_text("".join(json.dumps({**r, "rig": "another-rig"}) + "\n" for r in rows))
    log = tmp_path / "log.txt"
    with log.open("w") as f:
        calibrate.fit(start, [1], budget=2, record_path=rec, file=f)
    assert len(calls) > n
    assert "measured on another rig" in log.read_text()
    assert len(rec.read_text().splitlines()) > len(rows)      # the old rows are kept


def test_settings_are_checked_and_an_arm_change_retunes_the_tilt():
    with pytest.raises(ValueError, match="not NAME=VALUE"):
        calibrate.parse_settings(["arm.no_such_thing=1"])
    with pytest.raises(ValueError, match="not a number"):
        calibrate.parse_settings(["arm.tendon_slack=wide"])
    assert calibrate.parse_settings(["arm.tendon_slack=0.02"]) == {"arm.tendon_slack": 0.02}
    pb, pc = calibrate.with_settings({"arm.grasp_drop": 0.0})
    assert pb.arm.grasp_drop == pc.arm.grasp_drop == 0.0
    assert pb.arm.grasp_pitch_stiffness != SimParams.default("bending").arm.grasp_pitch_stiffness
    assert calibrate.static_tilts(pb) == pytest.approx((43.15, 21.51), abs=0.3)
    # variability cannot move the static tilt: nothing is re-tuned
    pv, _ = calibrate.with_settings({"variability.gauge_offset_v": 0.0})
    assert pv.arm.grasp_pitch_stiffness == SimParams.default("bending").arm.grasp_pitch_stiffness
    with pytest.raises(SimParamError, match="tendon_slack"):
        calibrate.with_settings({"arm.tendon_slack": -1.0})


def test_ablation_switches_off_one_source_at_a_time(monkeypatch):
    """Each variant gets exactly its own source(s) at 0 and every other value as calibrated (the
    metrics are replaced by a record of the parameters they were measured on)."""
    seen = []
    base = SimParams.default("bending").variability

    def fake_bar(sim, seed_set):
        seen.append(sim.params.variability)
        return {k: 0.0 for k in ("t2_pm2_summary", "t2_pm2_raw", "t2_pm3_summary", "t2_pm3_raw",
                                 "t2_interp_summary", "t3_heavy", "t3_exact", "t3_ybar", "f6a_exact",
                                 "f6a_sigma")} | {"f6b_acc": [0.0] * len(calibrate.FIG6B_WINDOWS)}

    monkeypatch.setattr(calibrate, "bar_metrics", fake_bar)
    monkeypatch.setattr(calibrate, "task1_metrics", lambda sims, s, masses: {"t1_bending_20": 0.5, "t1_camera_20": 0.5})
    import io
    out = io.StringIO()
    rows = calibrate.ablation_table([1], file=out)
    assert [r["variant"] for r in rows] == ["calibrated defaults", *calibrate.ABLATIONS]
    assert seen[0] == base
    for v, (name, params) in zip(seen[1:], calibrate.ABLATIONS.items()):
        names = {p.split(".")[1] for p in params}
        for f in type(base).__dataclass_fields__:
            assert getattr(v, f) == (0.0 if f in names else getattr(base, f)), (name, f)
    assert out.getvalue().count("\n") == 2 + len(rows)


def test_a_set_rig_that_diverges_is_one_line_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        calibrate.main(["--table", "--seed-sets", "1", "--set", "timing.physics_dt=0.003"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("s2l-sim calibrate: error: the physics diverged"), err


def test_fit_only_moves_the_named_parameters_and_records_the_whole_vector(monkeypatch, tmp_path):
    seen = []

    def fake_table(pb, pc, seed_sets, progress=None):
        seen.append((pb.variability.gauge_offset_v, pb.variability.camera_marker_offset_px))
        return [_metrics(t1_bending_20=0.675 - abs(pb.variability.gauge_offset_v - 0.2))] * len(seed_sets)

    monkeypatch.setattr(calibrate, "table_metrics", fake_table)
    start = [(lo + hi) / 2 for _n, lo, hi in calibrate.FIT_PARAMETERS]
    rec = tmp_path / "only.jsonl"
    best = calibrate.fit(start, [1], budget=5, record_path=rec, file=open("/dev/null", "w"),
                         only=["variability.gauge_offset_v"])
    rows = [json.loads(x) for x in rec.read_text().splitlines()]
    assert len(rows) == len(seen) >= 2 and len({v for v, _ in seen}) > 1        # it moved ...
    i = [n for n, _, _ in calibrate.FIT_PARAMETERS].index("variability.camera_marker_offset_px")
    assert all(r["values"][i] == start[i] and len(r["values"]) == len(start) for r in rows)   # ... alone
    assert best["names"] == [n for n, _, _ in calibrate.FIT_PARAMETERS]
    with pytest.raises(ValueError, match="not fitted"):
        calibrate.fit(start, [1], budget=2, record_path=rec, file=open("/dev/null", "w"), only=["arm.nothing"])


def test_only_without_fit_is_a_one_line_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        calibrate.main(["--table", "--only", "variability.gauge_offset_v"])
    assert e.value.code == 2 and "--only goes with --fit" in capsys.readouterr().err
