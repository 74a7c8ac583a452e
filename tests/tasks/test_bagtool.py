"""s2l-bag info / recover: a recorder killed with SIGKILL becomes a valid bag holding everything
older than 1 s before the kill; truncated files at any byte recover to readable bags."""
from __future__ import annotations

import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from s2l_common import bags
from s2l_common.bags import TopicInfo
from s2l_tasks.recording import Recording, RecordingError
from s2l_tasks.recovery import recover


def s2l_bag(*args: str) -> subprocess.CompletedProcess:
    from ros_harness import executable_path

    return subprocess.run([executable_path("s2l_tasks", "s2l-bag"), *args], capture_output=True,
                          text=True, timeout=120)


def event_bytes(i: int) -> bytes:
    msg = bags.make_msg("s2l_msgs/msg/TrialEvent", header=bags.header(i), trial_id=f"t{i}", kind=0,
                        container="bar", payload_mass_g=60.0, label="+3", detail="")
    return bags.serialize(msg, "s2l_msgs/msg/TrialEvent")


def write_bag(folder: Path, n: int, flush_every: int = 10, **limits) -> Recording:
    """A recording of n TrialEvents with a chunk closed every flush_every messages (left open)."""
    rec = Recording(folder, **limits)
    rec.add_topic(TopicInfo("/s2l/trial/events", "s2l_msgs/msg/TrialEvent"))
    for i in range(n):
        rec.write("/s2l/trial/events", 10**18 + i * 10**7, event_bytes(i))
        if (i + 1) % flush_every == 0:
            rec.flush()
    return rec


def trial_ids(folder: Path) -> list[str]:
    return [m.trial_id for _, _, _, m in bags.read_messages(folder)]


def test_truncated_file_recovers_every_closed_chunk_at_any_cut(tmp_path):
    write_bag(tmp_path / "full", 100, flush_every=10).flush()  # "killed": no footer, no metadata
    data = (tmp_path / "full" / "full_0.mcap").read_bytes()
    first_chunk_end = chunk_ends(tmp_path / "full" / "full_0.mcap")[0]
    previous = -1
    for cut in sorted({0, 8, 9, 40, len(data) // 7, len(data) // 3, len(data) // 2, len(data) - 1, len(data)}):
        folder = tmp_path / f"cut{cut}"
        folder.mkdir()
        (folder / f"cut{cut}_0.mcap").write_bytes(data[:cut])
        if cut < first_chunk_end:   # no complete chunk: nothing to recover, and it says so instead of "ok"
            with pytest.raises(RecordingError, match=f"nothing to recover from .*cut{cut}_0.mcap"):
                recover(folder)
            assert not (tmp_path / f"cut{cut}.recovered").exists()
            assert (folder / f"cut{cut}_0.mcap").read_bytes() == data[:cut]
            continue
        report = recover(folder)
        assert report.folder == tmp_path / f"cut{cut}.recovered"
        assert (folder / f"cut{cut}_0.mcap").read_bytes() == data[:cut]  # the input only read
        assert sorted(p.name for p in folder.iterdir()) == [f"cut{cut}_0.mcap"]
        ids = trial_ids(report.folder)  # rosbags reads it
        assert ids == [f"t{i}" for i in range(len(ids))]  # a prefix, in order, nothing invented
        assert len(ids) % 10 == 0 and len(ids) >= previous  # whole chunks; more data, more messages
        assert report.message_count == len(ids)
        previous = len(ids)
    assert previous == 100  # the complete data section recovers everything


def test_recover_after_a_split_keeps_complete_files_and_repairs_the_open_one(tmp_path):
    folder = tmp_path / "bag"
    rec = write_bag(folder, 50, flush_every=5, max_duration_ns=2 * 10**8)  # 20 messages per file
    rec.flush()
    before = {p.name: p.read_bytes() for p in folder.glob("*.mcap")}
    assert len(before) == 3
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap"]  # written at the splits

    out = tmp_path / "copy"
    report = recover(folder, out)
    assert {p.name: p.read_bytes() for p in folder.glob("*.mcap")} == before  # source untouched
    assert [f.status for f in report.files] == ["complete", "complete", "recovered"]
    assert trial_ids(out) == [f"t{i}" for i in range(50)]
    assert (out / "bag_0.mcap").read_bytes() == before["bag_0.mcap"]
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["bag_0.mcap", "bag_1.mcap", "bag_2.mcap"]
    assert [f["message_count"] for f in meta["files"]] == [20, 20, 10]


def test_cli_errors_are_clear_and_change_nothing(tmp_path):
    r = s2l_bag("recover", str(tmp_path / "missing"))
    assert r.returncode == 1 and "does not exist" in r.stderr
    (tmp_path / "empty").mkdir()
    r = s2l_bag("recover", str(tmp_path / "empty"))
    assert r.returncode == 1 and "no .mcap files" in r.stderr
    write_bag(tmp_path / "killed", 30).flush()
    r = s2l_bag("info", str(tmp_path / "killed"))
    assert r.returncode == 1 and "s2l-bag recover" in r.stderr
    existing = tmp_path / "exists"
    existing.mkdir()
    r = s2l_bag("recover", str(tmp_path / "killed"), "--out", str(existing))
    assert r.returncode == 1 and "already exists" in r.stderr
    assert not (tmp_path / "killed" / "metadata.yaml").exists()


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under a folder with its bytes (what "unchanged" is checked against)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_recover_writes_a_new_bag_beside_the_killed_one_and_prints_it(tmp_path):
    write_bag(tmp_path / "killed", 30).flush()
    before = tree(tmp_path / "killed")
    r = s2l_bag("recover", str(tmp_path / "killed"))
    assert r.returncode == 0, r.stderr
    out = tmp_path / "killed.recovered"
    assert f"recovered bag: {out}" in r.stdout
    assert tree(tmp_path / "killed") == before                    # the input is only read
    assert trial_ids(out) == [f"t{i}" for i in range(30)]
    r = s2l_bag("recover", str(tmp_path / "killed"))               # never over an earlier result
    assert r.returncode == 1 and "killed.recovered already exists" in r.stderr and "--out" in r.stderr
    assert trial_ids(out) == [f"t{i}" for i in range(30)]
    assert "PATH.recovered" in s2l_bag("recover", "--help").stdout


def chunk_ends(path: Path) -> list[int]:
    """Where each chunk of an MCAP file ends (the mcap stream reader, chunks not opened)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    ends = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    ends.append(f.tell())
        except Exception:
            pass   # the file's end: no footer
    return ends


def test_recover_refuses_a_file_it_cannot_parse_and_changes_nothing(tmp_path):
    """Random bytes, a file cut inside its only chunk and a file damaged mid-way: a one-line error
    naming the file and the parse error, exit status 1, the input byte-identical, no output."""
    import random

    full = tmp_path / "full"
    write_bag(full, 40, flush_every=40).flush()           # one chunk
    one_chunk = (full / "full_0.mcap").read_bytes()
    write_bag(tmp_path / "chunks", 40, flush_every=10).flush()
    chunks = (tmp_path / "chunks" / "chunks_0.mcap").read_bytes()
    damaged = bytearray(chunks)
    damaged[chunk_ends(tmp_path / "chunks" / "chunks_0.mcap")[1] - 20] ^= 0xFF   # 2nd chunk's CRC fails
    cases = {"random": (random.Random(1).randbytes(5000), "not an MCAP file"),
             "half": (one_chunk[:len(one_chunk) // 2], "nothing to recover"),
             "damaged": (bytes(damaged), "does not parse at byte")}
    for name, (data, why) in cases.items():
        folder = tmp_path / name
        folder.mkdir()
        (folder / f"{name}_0.mcap").write_bytes(data)
        r = s2l_bag("recover", str(folder))
        assert r.returncode == 1, (name, r.stdout, r.stderr)
        line = r.stderr.strip()
        assert "\n" not in line and "Traceback" not in line, (name, r.stderr)
        assert f"{name}_0.mcap" in line and why in line, (name, line)
        assert any(e in line for e in ("Error", "InvalidMagic", "EndOfFile", "magic")), (name, line)
        assert tree(folder) == {f"{name}_0.mcap": data}, name      # byte-identical, nothing added
        assert not (tmp_path / f"{name}.recovered").exists(), name


def test_info_on_a_generated_bag(tmp_path):
    from ros_harness import executable_path

    out = tmp_path / "sim"
    subprocess.run([executable_path("s2l_drivers", "s2l-sim"), "generate", "--trials", "1", "--positions",
                    "coor1", "--mass", "60", "--no-progress", "--out", str(out)], check=True,
                   capture_output=True, timeout=120)
    r = s2l_bag("info", str(out))
    assert r.returncode == 0, r.stderr
    counts = {}
    for topic, _type, _t, _msg in bags.read_messages(out):
        counts[topic] = counts.get(topic, 0) + 1
    lines = {line.split()[0]: line.split() for line in r.stdout.splitlines() if line.startswith("/")}
    assert {t: int(v[2]) for t, v in lines.items()} == counts
    assert float(lines["/s2l/bending/raw"][3]) == pytest.approx(50.0, rel=0.02)
    assert "duration: 3.300 s" in r.stdout


def killed_after_a_split(folder: Path) -> Recording:
    """A recording whose recorder died just after a split: metadata.yaml lists 2 files, a third
    (one flushed chunk, no footer) is not listed."""
    rec = write_bag(folder, 45, flush_every=5, max_duration_ns=2 * 10**8)   # 20 messages per file
    rec.flush()
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f"{folder.name}_0.mcap", f"{folder.name}_1.mcap"]
    assert (folder / f"{folder.name}_2.mcap").exists()
    return rec


def test_info_names_a_file_that_metadata_does_not_list(tmp_path):
    killed_after_a_split(tmp_path / "bag")
    r = s2l_bag("info", str(tmp_path / "bag"))
    assert r.returncode == 0, r.stderr
    assert "messages: 40" in r.stdout                   # what metadata.yaml lists is read
    warning = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warning) == 1 and "bag_2.mcap" in warning[0] and "s2l-bag recover" in warning[0], r.stderr
    assert "bag_2.mcap" in r.stdout                     # and the files line says it too
    r = s2l_bag("recover", str(tmp_path / "bag"))       # the fix the warning names
    assert r.returncode == 0, r.stderr
    assert trial_ids(tmp_path / "bag.recovered") == [f"t{i}" for i in range(45)]
    r = s2l_bag("info", str(tmp_path / "bag.recovered"))
    assert r.returncode == 0 and "messages: 45" in r.stdout and r.stderr == "", r.stderr


def test_info_on_a_damaged_bag_is_one_line_error(tmp_path):
    write_bag(tmp_path / "good", 30, flush_every=10).close()
    data = (tmp_path / "good" / "good_0.mcap").read_bytes()
    meta = (tmp_path / "good" / "metadata.yaml").read_text()
    damage = {"random": (b"\x89MCAP0\r\n" + bytes(range(256)) * 8, meta),
              "half": (data[:len(data) // 2], meta),
              "empty": (b"", meta),
              # the .mcap and metadata.yaml no longer agree on what the bag holds
              "count": (data, meta.replace("\n  message_count: 30\n", "\n  message_count: thirty\n"))}
    for name, (mcap, metadata) in damage.items():
        folder = tmp_path / name
        folder.mkdir()
        (folder / "good_0.mcap").write_bytes(mcap)
        (folder / "metadata.yaml").write_text(metadata)
        r = s2l_bag("info", str(folder))
        assert r.returncode == 1, (name, r.stdout)
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, (name, r.stderr)
        assert str(folder) in r.stderr and "cannot read bag" in r.stderr, (name, r.stderr)


@pytest.mark.ros
def test_sigkilled_recorder_is_recovered_with_all_but_the_last_second(ros, tmp_path):
    from s2l_msgs.msg import SensorBlock

    bag = tmp_path / "killed"
    blocks = ros.publisher(SensorBlock, "/s2l/bending/raw")
    proc = ros.launch("s2l_tasks", "recorder", bag_path=str(bag), max_bag_duration_s=1.0)
    assert ros.spin_until(lambda: blocks.get_subscription_count() > 0, 30)
    sent_at = []
    t_end = time.time() + 2.5
    k = 0
    while time.time() < t_end:  # 50 blocks/s, as live
        msg = SensorBlock(channel_names=["a"], num_samples=1, first_sample_index=k, data=[float(k)])
        blocks.publish(msg)
        sent_at.append(time.time())
        k += 1
        ros.spin_for(0.02)
    proc.send_signal(signal.SIGKILL)
    killed_at = time.time()
    proc.wait(timeout=10)

    r = s2l_bag("recover", str(bag))
    assert r.returncode == 0, r.stderr
    assert "recovered" in r.stdout and "/s2l/bending/raw" in r.stdout
    killed = bag
    bag = tmp_path / "killed.recovered"
    got = [m.first_sample_index for _, _, _, m in bags.read_messages(bag, ["/s2l/bending/raw"])]
    older = [i for i, t in enumerate(sent_at) if t < killed_at - 1.0]
    assert got[:len(older)] == older, "lost data older than 1 s before the kill"
    assert got == list(range(len(got)))  # in order, no holes
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(meta["relative_file_paths"]) >= 2  # the recorder had split by duration
    from test_recorder import read_mcap  # the mcap reader opens the recovered files too

    assert [m.first_sample_index for m in read_mcap(bag)["/s2l/bending/raw"]] == got
    shutil.rmtree(bag)
    shutil.rmtree(killed)
