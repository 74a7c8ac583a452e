"""Integration tests on bags recorded by the live graph (tests/fixtures/, made by
`scripts/s2l-run python tools/record_fixtures.py`; see tests/fixtures/README.md):

- replaying them into a fresh inference_node gives the estimates that were published live;
- retraining from them gives the committed readout (weights equal to 1e-6).
"""
from __future__ import annotations

import json
import pathlib
import subprocess

import numpy as np
import pytest

from ros_harness import executable_path

FIXTURES = pathlib.Path(__file__).resolve().parents[1] / "fixtures"
BAGS = [FIXTURES / "bags" / "bar60_m3", FIXTURES / "bags" / "bar60_p3"]


def test_fixtures_are_small_and_complete():
    size = sum(p.stat().st_size for p in FIXTURES.rglob("*") if p.is_file())
    assert size < 5e6, f"fixtures are {size / 1e6:.1f} MB"
    assert all((b / "metadata.yaml").is_file() for b in BAGS)


def test_retraining_gives_the_committed_readout(tmp_path):
    from s2l_inference.core import Readout

    model = tmp_path / "retrained.npz"
    proc = subprocess.run([executable_path("s2l_inference", "s2l-train"), *map(str, BAGS), "--representation",
                           "summary", "--model", str(model), "--no-progress"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    new, committed = Readout.load(model), Readout.load(FIXTURES / "retrained.npz")
    np.testing.assert_allclose(new.coef_, committed.coef_, rtol=0, atol=1e-6)
    np.testing.assert_allclose(new.params.mean, committed.params.mean, rtol=0, atol=1e-6)
    assert new.train_trial_ids == committed.train_trial_ids and len(new.train_trial_ids) == 4


@pytest.mark.ros
@pytest.mark.parametrize("bag", BAGS, ids=lambda b: b.name)
@pytest.mark.flaky(reruns=2)  # timing over DDS on 2 shared cores; a miss is a drop, not a bug
def test_replay_into_inference_gives_the_recorded_estimates(ros, bag):
    from s2l_msgs.msg import ComEstimate

    recorded = {e["trial_id"]: e for e in json.loads((FIXTURES / "estimates.json").read_text())}
    got = ros.collect(ComEstimate, "/s2l/com/estimate")
    node = ros.launch("s2l_inference", "inference_node", readout=str(FIXTURES / "live_readout.npz"),
                      candidates="-3,+3", use_sim_time=True)

    def inference_listens():   # this very node, not another subscriber of the topics
        return all(any(i.node_name == "inference_node" for i in ros.node.get_subscriptions_info_by_topic(t))
                   for t in ("/s2l/bending/raw", "/s2l/trial/events"))
    assert ros.spin_until(inference_listens, timeout=60), ros.stop(node)
    ros.launch("s2l_tasks", "player", bag=str(bag), rate=2.0,   # faster can overflow under load
               topics=["/s2l/bending/raw", "/s2l/trial/events"],
               wait_for_subscribers=["/s2l/bending/raw", "/s2l/trial/events"])
    assert ros.spin_until(lambda: len(got) >= 2, timeout=90), ros.stop(node)
    for est in got:
        ref = recorded[est.trial_id]
        assert (est.label, est.status) == (ref["label"], ref["status"])
        np.testing.assert_allclose(est.output, ref["output"], rtol=0, atol=1e-5)
