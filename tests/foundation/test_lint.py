"""The lint: ruff over the tree (ruff.toml), in `make test`, so that CI fails on a violation.

ruff is pinned in requirements/python.txt, so a missing or different ruff fails here too: its
rules and fixes change between releases. `tools/lint.sh` (or `make lint`) runs the same check
by hand; `tools/lint.sh --fix FILE...` applies ruff's fixes.
"""
from __future__ import annotations

import importlib.metadata
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: The files checked so far: the ones cleaned while others still edit the rest of the tree (bag
#: layer, window cutter, simulator). Once the tree-wide pass lands, this list becomes everything:
#: LINTED = ("ros2_ws/src", "tests", "bench", "tools"), what tools/lint.sh checks.
LINTED = (
    "bench/bench_drivers.py",
    "bench/bench_inference.py",
    "bench/bench_offline.py",
    "bench/bench_readout.py",
    "bench/bench_recorder.py",
    "bench/bench_sim.py",
    "bench/run_all.py",
    "ros2_ws/src/s2l_common/s2l_common/__init__.py",
    "ros2_ws/src/s2l_common/s2l_common/blocks.py",
    "ros2_ws/src/s2l_common/s2l_common/contract.py",
    "ros2_ws/src/s2l_common/s2l_common/diagnostics.py",
    "ros2_ws/src/s2l_common/s2l_common/labels.py",
    "ros2_ws/src/s2l_common/s2l_common/node_main.py",
    "ros2_ws/src/s2l_common/s2l_common/params.py",
    "ros2_ws/src/s2l_common/s2l_common/paths.py",
    "ros2_ws/src/s2l_common/s2l_common/plain.py",
    "ros2_ws/src/s2l_common/s2l_common/topics.py",
    "ros2_ws/src/s2l_common/setup.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/camera_tracker_node.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/daq.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/daq_driver_node.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/maestro.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/rig_sim_node.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/servo_bus.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/servo_driver_node.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/servo_map.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/__init__.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/_gl.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/batch.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/cli.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/dataset.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/model.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/params.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/physics.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/resample.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/sensors.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/stepper.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/sim/variability.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/track_video.py",
    "ros2_ws/src/s2l_drivers/s2l_drivers/tracker.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/__init__.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/_version.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/analysis.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/errors.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/features.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/model_file.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/readout.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/targets.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/trials.py",
    "ros2_ws/src/s2l_inference/s2l_inference/core/validation.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/demo.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/demo_figure.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/demo_tally.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/graph.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/__init__.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/calibrate.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/cli.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/datasets.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/experiments.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/figures.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/findings.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/judging.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/report.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/seed_sets.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/paper/targets.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/primitives.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/sequencer.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/session.py",
    "ros2_ws/src/s2l_tasks/s2l_tasks/sim_cli.py",
    "tests/core/conftest.py",
    "tests/core/test_analysis.py",
    "tests/core/test_features.py",
    "tests/core/test_model_file.py",
    "tests/core/test_readout.py",
    "tests/core/test_targets.py",
    "tests/core/test_trials.py",
    "tests/core/test_validation.py",
    "tests/foundation/import_graph.py",
    "tests/foundation/msgfill.py",
    "tests/foundation/sensor_block_publisher.py",
    "tests/foundation/test_dds.py",
    "tests/foundation/test_executables.py",
    "tests/foundation/test_interfaces.py",
    "tests/foundation/test_layers.py",
    "tests/foundation/test_lint.py",
    "tests/foundation/test_package_xml.py",
    "tests/foundation/test_plain.py",
    "tests/foundation/test_readme.py",
    "tests/paper/test_calibration.py",
    "tests/paper/test_dataset_sources.py",
    "tests/paper/test_judging.py",
    "tests/paper/test_report_quick.py",
    "tests/paper/test_seed_sets.py",
    "tests/sim/test_live_matches_batch.py",
    "tests/sim/test_resample.py",
    "tests/sim/test_sim_data.py",
    "tests/sim/test_sim_physics.py",
)


def _pinned_version() -> str:
    pins = re.findall(r"^ruff==(\S+)$", (ROOT / "requirements" / "python.txt").read_text(), re.MULTILINE)
    assert len(pins) == 1, "requirements/python.txt must pin ruff exactly once (ruff==X.Y.Z)"
    return pins[0]


def test_ruff_is_installed_at_the_pinned_version():
    pinned = _pinned_version()
    try:
        installed = importlib.metadata.version("ruff")
    except importlib.metadata.PackageNotFoundError:
        raise AssertionError(f"ruff is not installed; requirements/python.txt pins ruff=={pinned} "
                             "(make build installs it)") from None
    assert installed == pinned, (f"ruff {installed} is installed, requirements/python.txt pins {pinned}; "
                                 "run make build (or pip install the pin)")


def test_linted_files_pass_ruff():
    missing = [p for p in LINTED if not (ROOT / p).is_file()]
    assert not missing, f"LINTED names files that do not exist (renamed or removed?): {missing}"
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                           *LINTED], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, ("ruff found violations (tools/lint.sh --fix FILE... fixes many):\n"
                                  + proc.stdout + proc.stderr)
