"""`s2l-bag export` (the real executable) on bags of the simulated rig (real MuJoCo): the Parquet
table read back with pyarrow and the per-channel bag with rosbags and the mcap reader hold exactly
the source's samples, computed here independently from the source's SensorBlocks, MarkerFrames
and TrialEvents; an existing output is never touched."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from s2l_common.bags.reading import raw_messages, read_messages
from s2l_common.contract import SHAKE_END, WINDOW_END, stamp_to_ns

pytestmark = pytest.mark.ros   # runs the installed executable


@pytest.fixture(scope="module")
def sim_bag(tmp_path_factory):
    from s2l_drivers.sim.dataset import dataset_specs, generate_bag
    from s2l_drivers.sim.params import SimParams

    params = SimParams.default("bending")
    out = tmp_path_factory.mktemp("export") / "bar60"
    generate_bag(out, params, dataset_specs(params, "bar", [60], ["-3", "+3"], 2, seed=8), seed=8)
    return out


def s2l_bag(*args, check=True):
    from ros_harness import executable_path

    proc = subprocess.run([executable_path("s2l_tasks", "s2l-bag"), *args], capture_output=True, text=True,
                          timeout=300)
    if check:
        assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def source_samples(bag, topic="/s2l/bending/raw"):
    """(stamps [ns], samples (N, C), channel names) of every sample of the source, from its blocks
    or frames (sample k of a block at stamp + k / rate)."""
    stamps, rows, names = [], [], None
    for _, _, _, m in read_messages(bag, [topic]):
        if topic == "/s2l/bending/raw":
            names = list(m.channel_names)
            block = np.asarray(m.data, np.float32).reshape(m.num_samples, len(names))
            t0 = stamp_to_ns(m.header.stamp)
            stamps += [t0 + int(round(k * 1e9 / m.sample_rate_hz)) for k in range(m.num_samples)]
            rows.append(block)
        else:
            names = [f"{i}_{a}" for i in m.marker_ids for a in "xy"]
            stamps.append(stamp_to_ns(m.header.stamp))
            rows.append(np.asarray(m.xy, np.float32)[None, :])
    return np.array(stamps, np.int64), np.concatenate(rows), names


def source_trials(bag):
    """trial id -> (label, SHAKE_END, WINDOW_END) from the source's events."""
    out: dict = {}
    for _, _, _, m in read_messages(bag, ["/s2l/trial/events"]):
        label, ends = out.setdefault(m.trial_id, (m.label, {}))
        ends.setdefault(m.kind, stamp_to_ns(m.header.stamp))
    return {tid: (label, ends[SHAKE_END], ends[WINDOW_END]) for tid, (label, ends) in out.items()}


def expected_rows(bag, topic="/s2l/bending/raw", tol_ns=1000):
    """trial id -> (label, stamps, samples) of the samples from SHAKE_END to before WINDOW_END."""
    stamps, samples, names = source_samples(bag, topic)
    out = {}
    for tid, (label, end, wend) in source_trials(bag).items():
        sel = (stamps >= end - tol_ns) & (stamps < wend - tol_ns)
        out[tid] = (label, stamps[sel], samples[sel], end)
    return out, names


def test_parquet_rows_are_the_source_samples(sim_bag, tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "exp"
    proc = s2l_bag("export", str(sim_bag), "--out", str(out), "--no-progress")
    assert "exported 4 trials" in proc.stdout, proc.stdout
    table = pq.read_table(out / "trials.parquet")
    want, names = expected_rows(sim_bag)
    assert table.column_names[:8] == ["trial_id", "label", "container", "payload_mass_g", "bag", "sample",
                                      "stamp_ns", "t_since_shake_end_s"]
    assert table.column_names[8:] == names and len(names) == 12
    assert table.num_rows == sum(len(s) for _, s, _, _ in want.values())
    df = table.to_pydict()
    tids = np.array(df["trial_id"])
    assert set(tids) == set(want)
    for tid, (label, stamps, samples, end) in want.items():
        rows = np.flatnonzero(tids == tid)
        assert {df["label"][i] for i in rows} == {label}
        assert np.array_equal(np.array(df["stamp_ns"])[rows], stamps)
        assert np.allclose(np.array(df["t_since_shake_end_s"])[rows], (stamps - end) / 1e9, atol=1e-9)
        assert abs(df["t_since_shake_end_s"][rows[0]]) < 1e-3          # starts at SHAKE_END
        for c, name in enumerate(names):
            assert np.array_equal(np.array(df[name], np.float32)[rows], samples[:, c]), (tid, name)
    assert table.schema.field("gauge_m1_a").type == "float"          # float32, the recorded values
    assert b"s2l" in table.schema.metadata


def test_channel_bag_holds_every_sample_on_its_own_topic(sim_bag, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    out = tmp_path / "exp"
    s2l_bag("export", str(sim_bag), "--out", str(out), "--formats", "bag", "--no-progress")
    assert sorted(p.name for p in out.iterdir()) == ["channels"]
    want, names = expected_rows(sim_bag)
    stamps = np.concatenate([s for _, s, _, _ in want.values()])
    samples = np.concatenate([v for _, _, v, _ in want.values()])
    order = np.argsort(stamps, kind="stable")
    stamps, samples = stamps[order], samples[order]
    with AnyReader([out / "channels"]) as r:    # nothing but the bag's own definitions
        got: dict = {}
        for c, t, raw in r.messages():
            got.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
        types = {c.topic: c.msgtype for c in r.connections}
    for c, name in enumerate(names):
        topic = f"/s2l/bending/ch/{name}"
        assert types[topic] == "std_msgs/msg/Float64"
        ts = np.array([t for t, _ in got[topic]])
        vs = np.array([m.data for _, m in got[topic]])
        assert np.array_equal(ts, stamps) and np.array_equal(vs, samples[:, c].astype(np.float64)), name
    # the trial events and estimates are the source's bytes
    src = [(t, raw) for _, t, raw in raw_messages(sim_bag, ["/s2l/trial/events"])]
    assert [(t, bytes(r)) for _, t, r in raw_messages(out / "channels", ["/s2l/trial/events"])] == src
    with open(out / "channels" / "channels_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = 0
        for _, _channel, message, decoded in reader.iter_decoded_messages(topics=["/s2l/bending/ch/gauge_m3_b"]):
            k = n
            assert message.log_time == stamps[k] and decoded.data == float(samples[k, names.index("gauge_m3_b")])
            n += 1
    assert n == len(stamps)
    from s2l_common.bags.metadata import read_metadata
    meta = {t["topic_metadata"]["name"]: t["topic_metadata"]
            for t in read_metadata(out / "channels")["topics_with_message_count"]}
    assert meta["/s2l/bending/ch/gauge_m1_a"]["offered_qos_profiles"][0]["reliability"] == "reliable"


def test_camera_export_and_window(sim_bag, tmp_path):
    import pyarrow.parquet as pq

    out = tmp_path / "cam"
    s2l_bag("export", str(sim_bag), "--out", str(out), "--sensing", "camera", "--window", "1.0",
            "--formats", "parquet", "--no-progress")
    table = pq.read_table(out / "trials.parquet")
    want, names = expected_rows(sim_bag, "/s2l/camera/markers")
    assert table.column_names[8:] == names and names[:2] == ["m00_x", "m00_y"]
    tids = np.array(table.column("trial_id").to_pylist())
    for tid, (_label, stamps, samples, end) in want.items():
        n = int(np.sum(stamps < end + 1_000_000_000 - 1000))       # frames of the 1 s window
        rows = np.flatnonzero(tids == tid)
        assert len(rows) == n
        assert np.array_equal(np.array(table.column("m07_y").to_pylist(), np.float32)[rows],
                              samples[:n, names.index("m07_y")])


def test_existing_output_is_never_touched(sim_bag, tmp_path):
    out = tmp_path / "exp"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    proc = s2l_bag("export", str(sim_bag), "--out", str(out), check=False)
    assert proc.returncode == 1 and "already exists" in proc.stderr and "--out" in proc.stderr
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    proc = s2l_bag("export", str(tmp_path / "nope"), "--out", str(tmp_path / "new"), check=False)
    assert proc.returncode == 1 and "does not exist" in proc.stderr and not (tmp_path / "new").exists()
    proc = s2l_bag("export", str(sim_bag), "--out", str(tmp_path / "w"), "--window", "-1", check=False)
    assert proc.returncode == 2 and "positive" in proc.stderr


def test_unlabelled_trials_export_with_a_null_label(tmp_path):
    """A session without labels (a Regrasp recording) still exports; label is null."""
    import pyarrow.parquet as pq

    from offline.synthetic_bags import write_synthetic_bag
    from s2l_tasks.bag_export import export_trials

    bag = tmp_path / "unlabelled"
    write_synthetic_bag(bag, [{"trial_id": "r1", "label": ""}, {"trial_id": "r2", "label": "coor2"}])
    res = export_trials([bag], parquet=tmp_path / "t.parquet")
    assert res.n_trials == 2
    df = pq.read_table(tmp_path / "t.parquet").to_pydict()
    assert {(t, l) for t, l in zip(df["trial_id"], df["label"])} == {("r1", None), ("r2", "coor2")}
