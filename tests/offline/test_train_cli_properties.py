"""s2l-train and s2l-bag as subprocesses on generated bad input (few examples: each run starts a
Python process): a damaged label file or bag ends with exit status 2 (s2l-train) / 1 (s2l-bag)
and one error line, never a traceback; a valid one trains (so the property can fail)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest
import yaml
from hypothesis import Phase, given, settings, strategies as st

from mutations import byte_edits, damage, edited_document, one_line
from ros_harness import executable_path
from s2l_common.bags import reading
from s2l_common.bags.metadata import METADATA_FILE, dump_yaml, load_yaml
from synthetic_bags import synthetic_trials, write_synthetic_bag
from test_train_cli import s2l_train

#: r13b's bag layer: every read failure is one BagReadError (s2l-bag info prints it in one line)
R13B_MERGED = hasattr(reading, "unlisted_files")
R13B = pytest.mark.xfail(not R13B_MERGED, strict=False,
                         reason="fixed by branch r13b (a damaged bag read by s2l-train, s2l-bag info)")

LABELS = {f"T-{i:03d}": {"label": f"coor{1 + i % 4}", "payload_mass_g": 100.0} for i in range(8)}
few = settings(max_examples=4)
#: until r13b is merged the damaged-bag property fails: report the example found, do not minimise it
few_until_r13b = settings(max_examples=4, **({} if R13B_MERGED else {"phases": [Phase.explicit, Phase.generate]}))


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory):
    """Eight unlabelled cross trials (two per position): s2l-train needs the label file."""
    path = tmp_path_factory.mktemp("cli") / "bag"
    write_synthetic_bag(path, [dict(t, label="") for t in synthetic_trials(2)])
    return path


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("runs")


def run(exe, *args):
    return subprocess.run([exe, *map(str, args)], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ))


def check_failure(p, prog, code):
    """Exit status ``code``, no traceback, and one line on stderr naming the program."""
    assert "Traceback" not in p.stderr, p.stderr
    assert p.returncode == code, (p.returncode, p.stderr)
    err = p.stderr.strip()
    assert one_line(err) and err.startswith(f"{prog}"), p.stderr


def test_the_valid_label_file_trains(small_bag, work):
    labels = work / "ok.yaml"
    labels.write_text(yaml.safe_dump(LABELS))
    p = run(s2l_train(), small_bag, "--labels", labels, "--window", "2.0", "--model", work / "ok.npz",
            "--no-progress", "--protocol", "loo")
    assert p.returncode == 0, p.stderr


@few
@given(doc=edited_document(LABELS), suffix=st.sampled_from([".yaml", ".json"]))
def test_s2l_train_on_a_damaged_label_file_fails_in_one_line(small_bag, work, doc, suffix):
    labels = work / f"labels{suffix}"
    try:
        labels.write_text(json.dumps(doc) if suffix == ".json" else yaml.safe_dump(doc))
    except (ValueError, TypeError):
        return
    model = work / "m.npz"
    p = run(s2l_train(), small_bag, "--labels", labels, "--window", "2.0", "--model", model, "--no-progress",
            "--protocol", "loo")
    if p.returncode != 0:
        check_failure(p, "s2l-train: error:", 2)


@R13B
@few_until_r13b
@given(edits=byte_edits)
def test_s2l_train_on_a_damaged_bag_fails_in_one_line(small_bag, work, edits):
    bag = work / "damaged"
    if bag.exists():
        shutil.rmtree(bag)
    shutil.copytree(small_bag, bag)
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(damage(mcap.read_bytes(), edits))
    labels = work / "ok.yaml"
    labels.write_text(yaml.safe_dump(LABELS))
    p = run(s2l_train(), bag, "--labels", labels, "--window", "2.0", "--model", work / "m.npz", "--no-progress",
            "--protocol", "loo")
    if p.returncode != 0:
        check_failure(p, "s2l-train: error:", 2)


@R13B
def test_s2l_bag_info_on_a_metadata_yaml_that_does_not_add_up_fails_in_one_line(small_bag, work):
    """A message count that is text: rosbags reads the file, the sum fails (TypeError)."""
    bag = work / "info"
    if bag.exists():
        shutil.rmtree(bag)
    shutil.copytree(small_bag, bag)
    doc = load_yaml((bag / METADATA_FILE).read_text())
    doc["rosbag2_bagfile_information"]["topics_with_message_count"][0]["message_count"] = "many"
    (bag / METADATA_FILE).write_text(dump_yaml(doc))
    check_failure(run(executable_path("s2l_tasks", "s2l-bag"), "info", bag), "s2l-bag info:", 1)
