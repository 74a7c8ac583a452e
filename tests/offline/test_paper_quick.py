"""Smoke test of `s2l-paper --quick`: every stage runs through bags, the report states what it
measured (numbers in README.md are the ones in results.json), figures are small PNGs."""
from __future__ import annotations

import json

import yaml

from s2l_inference.offline import paper


def test_paper_quick_report(tmp_path):
    out = tmp_path / "report"
    res = paper.run(out, quick=True, seed=3, keep_data=None, progress=False, command="s2l-paper --quick")
    readme = (out / "README.md").read_text()
    for section in ("## Task I", "## Task II", "## Task III", "## Figure 6A", "## Figure 6B", "## Datasets"):
        assert section in readme
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == sorted(["task1_confusion.png", "task1_fisher.png", "task2_outputs.png", "task2_pls.png",
                           "task3.png", "fig6a.png", "fig6b.png"])
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size < 200_000
        assert f"]({p.name})" in readme
    saved = json.loads((out / "results.json").read_text())
    # every dataset is stated with its seed, and its sim_params.yaml is there with that seed
    assert len(saved["datasets"]) == len(list((out / "datasets").glob("*.yaml"))) == 11
    for ds in saved["datasets"]:
        meta = yaml.safe_load((out / "datasets" / f"{ds['name']}.yaml").read_text())
        assert meta["seed"] == ds["seed"] and meta["n_trials"] == ds["n_trials"]
        assert f"| {ds['seed']} |" in readme
    assert saved["datasets"][0]["seed"] == 3
    # the tables carry the measured counts
    for row in res["task1"]["rows"]:
        assert f"{row['raw_mean']:.1f}/{row['total']}" in readme
    assert res["task2"]["pm2_summary"]["counts"] in readme
    d = res["task3"]["demo"]
    assert f"{d['tilt_first']:.2f} deg" in readme and f"{d['tilt_second']:.2f} deg" in readme
    # the regrasp really moved the grasp toward the inferred side and changed the tilt
    assert abs(d["regrasp_cells"]) == 2 and d["tilt_first"] != d["tilt_second"]
    assert "s2l-paper --quick" in readme
