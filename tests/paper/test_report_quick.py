"""Smoke test of `s2l-paper --quick` on two seed sets (the first through bags, the second in
memory): every stage runs, the summary table holds every target row with its per-seed values
and met / not met, the numbers in README.md are the ones in results.json, figures are small
PNGs, every dataset is stated with its seed-set seed."""
from __future__ import annotations

import json

import yaml

from s2l_tasks.paper import cli, robustness, seed_sets as T
from s2l_tasks.paper.targets import ROWS, TUNING_SEED_MIN


def test_paper_quick_report(tmp_path):
    out = tmp_path / "report"
    res = cli.run(out, quick=True, seed_sets=[3, 4], keep_data=None, progress=False,
                    command="s2l-paper --quick --seed-sets 3 4", robustness_sets=[9])
    readme = (out / "README.md").read_text()
    for section in ("## Summary: the target table", "## Task I", "## Task II", "## Task III", "## Figure 6A",
                    "## Figure 6B", "## Beyond the paper", "## Beyond the paper: camera markers and bending gauges",
                    "## Beyond the paper: a readout that keeps up", "## Findings", "## Datasets", "## Run"):
        assert section in readme
    assert readme.index("## Summary") < readme.index("## Task I")
    assert f"Tuning seeds: {T.TUNING_SEEDS_TEXT}; evaluation seed sets: 3, 4" in readme
    assert "indicative" in readme            # fewer than five seed sets
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == sorted(["task1_confusion.png", "task1_fisher.png", "task2_outputs.png", "task2_pls.png",
                           "task3.png", "fig6a.png", "fig6b.png", "coverage.png", "anytime.png",
                           "reshake.png", "fusion.png", "drift.png"])
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size < 200_000
        assert f"]({p.name})" in readme
    saved = json.loads((out / "results.json").read_text())

    # one row per line of the target table, each with one value per seed set, in the README
    keys = [r["key"] for r in saved["rows"]]
    assert keys == ["task1_bending", "task1_camera", "task1_am", "task2_pm2", "task2_pm3", "task2_interp",
                    "task3", "fig6a", "fig6b", "tilt"]
    for r in saved["rows"]:
        assert len(r["per_seed"]) == 2 and isinstance(r["met"], bool)
        line = next(l for l in readme.splitlines() if l.startswith(f"| {r['result']} |"))
        assert r["simulated"] in line and ("**met**" if r["met"] else "**not met**") in line

    # seed sets: the first through bags, the second in memory; seeds from the mapping
    assert saved["sources"] == {"3": "bags", "4": "memory"}
    # 22 of the paper (+ 12 per seed set: Task III's spread over 6 more pairs), 36 per seed set
    # beyond it (quick: 2 masses x 2 sensings x train/test, 3 + 1 OOD
    # cross sets, 2 + 2 bar calibration / test sets, 3 + 1 OOD bar sets, 2 re-shake sets, 4 fused-sensing
    # sets, per drift task a training set and the test, new-trials and refit sets of the hours 0 and 8)
    assert len(saved["datasets"]) == len(list((out / "datasets").glob("*.yaml"))) == 22 + 2 * (12 + 36)
    for ds in saved["datasets"]:
        assert ds["seed"] == T.dataset_seed(ds["seed_set"], ds["key"])
        meta = yaml.safe_load((out / "datasets" / f"{ds['name']}.yaml").read_text())
        assert meta["seed"] == ds["seed"] and meta["n_trials"] == ds["n_trials"]
        assert f"| {ds['seed']} |" in readme
    # (re-shakes of one grasp exist only in memory: s2l-sim generate records one shake per grasp)
    # (and the fused-sensing and drift sets: in memory too, they are not Task I-III's bag path)
    assert {ds["source"] for ds in saved["datasets"] if ds["seed_set"] == 3 and ds["shakes"] == 1
            and not ds["key"].startswith(("fusion_", "drift_", "task3_spread_"))} == {"bags"}
    reshake = [ds for ds in saved["datasets"] if ds["shakes"] > 1]
    assert len(reshake) == 4 and {ds["source"] for ds in reshake} == {"memory"}
    drift = [ds for ds in saved["datasets"] if ds["key"].startswith("drift_")]
    assert {ds["session_h"] for ds in drift} == {0.0, 8.0} and len(drift) == 20
    assert "Re-shake when unsure" in readme and "more training/test dataset pairs" in readme
    assert {ds["source"] for ds in saved["datasets"] if ds["seed_set"] == 4} == {"memory"}

    # the row values are the per-seed-set results
    s3, s4 = res["sets"]["3"], res["sets"]["4"]
    t2 = next(r for r in res["rows"] if r["key"] == "task2_pm2")
    assert t2["values"]["summary"] == [s3["task2"]["pm2_summary"]["correct"], s4["task2"]["pm2_summary"]["correct"]]
    tilt = next(r for r in res["rows"] if r["key"] == "tilt")
    assert tilt["values"]["first"] == [s3["task3"]["demo"]["static_first"], s4["task3"]["demo"]["static_first"]]
    # the demo's regrasp really moved the grasp and changed the tilt; its tilts are in the README
    for s in (s3, s4):
        d = s["task3"]["demo"]
        assert abs(d["regrasp_cells"]) == 2 and d["tilt_first"] != d["tilt_second"]
        # its readout is trained on both sides (a +3-only readout would answer +3.00 every time)
        assert d["train_labels"] == {"-3": 3, "+3": 3} and abs(d["ybar"] - 3.0) > 1e-6
        assert f"{d['tilt_first']:.2f} deg" in readme and f"{d['static_first']:.2f} deg" in readme
    assert "s2l-paper --quick --seed-sets 3 4" in readme
    # beyond the paper: every coverage curve is a share per level; the OOD table names each case
    for s in (s3, s4):
        b = s["beyond"]
        for cov in b["coverage"].values():
            assert len(cov["coverage"]) == len(cov["levels"]) and all(0 <= c <= 1 for c in cov["coverage"])
            assert all(x <= y + 1e-12 for x, y in zip(cov["coverage"], cov["coverage"][1:]))   # grows with the level
        assert set(b["ood"]) == {"task1_bending", "task3_bar"}
        for any_ in b["anytime"].values():   # deciding later never decides before the first window
            assert all(any_["windows"][0] <= p["median_decision_s"] <= any_["windows"][-1] for p in any_["sweep"])
        for case in b["ood"]["task3_bar"]["flagged"]:
            assert f"| {case} |" in readme
    assert saved["findings"] and saved["findings"][0].startswith(f"{sum(r['met'] for r in saved['rows'])} of 10")

    # the robustness table: the same ten rows on its own seed set, each in the README with its verdict
    rb = saved["robustness"]
    assert rb["seed_sets"] == [9] and len(rb["per_set"]) == 1
    assert [r["key"] for r in rb["rows"]] == keys      # the same rows as the judged table, by key
    assert "### The same table on 1 more seed set (9)" in readme
    for r in rb["rows"]:
        assert f"| {r['name']} | {r['value']} | {'met' if r['met'] else '**not met**'} | {r['met_sets']}/1 |" in readme
        assert r["met_sets"] == int(r["met"])   # one seed set: its verdict is the mean's
    assert any(line.startswith("Robustness: on 1 more seed set the same table") for line in saved["findings"])


def test_paper_cli_refuses_bad_seed_sets(capsys):
    import pytest

    with pytest.raises(SystemExit) as e:
        cli.main(["--out", "/nonexistent", "--seed-sets", "1", "1"])
    assert e.value.code == 2 and "given twice" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--out", "/nonexistent", "--seed", "1", "--seed-sets", "2"])
    with pytest.raises(SystemExit) as e:
        cli.main(["--out", "/nonexistent", "--seed-sets", "1", "2", "--robustness-seed-sets", "2", "3"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "also evaluation seed sets" in err and "--robustness-seed-sets 3 4" in err
    with pytest.raises(SystemExit) as e:
        cli.main(["--out", "/nonexistent", "--robustness-seed-sets", "900"])
    assert e.value.code == 2 and "--robustness-seed-sets: seed sets must be 1..899" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        cli.main(["--out", "/nonexistent", "--no-robustness", "--robustness-seed-sets", "7"])
    assert e.value.code == 2 and "not allowed with" in capsys.readouterr().err


def test_the_robustness_table_is_measured_on_evaluation_seeds_only(monkeypatch):
    """Every dataset seed the robustness table asks for lies in its own slots of its seed sets,
    below the tuning seeds (a table measured on tuning seeds would judge the rig on its own fit)."""
    seen = []

    def fake_table_metrics(pb, pc, sets, progress=None, seed_of=None):
        seen.extend(seed_of(s, k) for s in sets for k in (0, 12, 50, 56))
        return [{"tilt_first": 0.0} for _ in sets]

    monkeypatch.setattr(robustness, "table_metrics", fake_table_metrics)
    monkeypatch.setattr(robustness, "mean_metrics", lambda per: per[0])
    monkeypatch.setattr(robustness, "ROWS", [])
    out = robustness.robustness_table([6, 7])
    assert out["seed_sets"] == [6, 7] and out["rows"] == []
    assert seen == [T.robustness_seed(s, k) for s in (6, 7) for k in (0, 12, 50, 56)]
    assert all(1000 * s + T.ROBUSTNESS_SLOT0 <= x < 1000 * (s + 1) and x < TUNING_SEED_MIN
               for x, s in zip(seen, [6] * 4 + [7] * 4))
    assert all(r.key for r in ROWS) and len({r.key for r in ROWS}) == len(ROWS)


def test_default_robustness_sets_follow_the_evaluation_sets():
    assert cli.default_robustness_sets([1, 2, 3, 4, 5]) == list(range(6, 16))
    assert cli.default_robustness_sets([3, 8]) == list(range(9, 19))
    # near the last seed set they are topped up from 1 upward, never an evaluation set
    assert cli.default_robustness_sets([T.MAX_SEED_SET - 1]) == [T.MAX_SEED_SET] + list(range(1, 10))
    assert cli.default_robustness_sets([T.MAX_SEED_SET, 2]) == [1] + list(range(3, 12))
