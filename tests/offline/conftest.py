"""Fixtures of the offline-training tests: real MCAP bags, written by the simulated rig
(``generate_bag``, real MuJoCo) or, for the malformed cases, by ``s2l_common.bags.BagWriter``
with exactly the defect under test. Everything is read back with rosbags."""
from __future__ import annotations

import pytest

from s2l_drivers.sim.dataset import dataset_specs, generate_bag
from s2l_drivers.sim.params import SimParams
from synthetic_bags import SEED


@pytest.fixture(scope="session")
def bend_params():
    return SimParams.default("bending")


@pytest.fixture(scope="session")
def cross_bag(tmp_path_factory, bend_params):
    """12 trials (3 per coor), 100 g, gauges + markers, seed 5."""
    out = tmp_path_factory.mktemp("sim") / "cross100"
    specs = dataset_specs(bend_params, "cross", [100], None, 3, seed=SEED)
    generate_bag(out, bend_params, specs, seed=SEED)
    return out, specs


@pytest.fixture(scope="session")
def bar_bag(tmp_path_factory, bend_params):
    """Bar, 60 g at -3, +3 and +4 (3 trials each), gauges only, seed 6."""
    out = tmp_path_factory.mktemp("sim") / "bar60"
    specs = dataset_specs(bend_params, "bar", [60], ["-3", "+3", "+4"], 3, seed=6)
    generate_bag(out, bend_params, specs, seed=6, sensors=("gauges",))
    return out, specs


