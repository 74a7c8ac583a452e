"""Model file: round trip, provenance, compatibility checks, corrupt / foreign files; the
readout's state export / import that the file stores."""

import datetime as dt
import io
import json
import os
import pathlib
import stat
import zipfile

import numpy as np
import pytest

from model_checksums import array_digest, members, model_digest
from s2l_inference.core import (
    MODEL_FORMAT_VERSION,
    ModelCompatibilityError,
    ModelFileError,
    ModelVersionError,
    NotFittedError,
    Readout,
    S2LDataError,
    __version__,
    balanced_loo,
    read_model_file,
    window_trials,
)


@pytest.fixture
def fitted(synth):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    full = synth(labels, T=130, C=3, fs=100.0, seed=21, as_trial=True, shake_s=0.2)
    win = window_trials(full, window_s=1.0, delay_s=0.05)
    return Readout("summary").fit_labels(win, None, "cross"), win


def _rewrite(src, dst, edit_meta=None, edit_arrays=None, keep_digests=False):
    """Copy a model file, optionally editing metadata/arrays; unless keep_digests, re-sign it
    (the array checksums and, from format 2 on, the model checksum) as a writer would."""
    arrays, meta = members(src)
    if edit_arrays:
        edit_arrays(arrays)
    if not keep_digests:
        meta["arrays_sha256"] = {k: array_digest(v) for k, v in arrays.items()}
    if edit_meta:
        edit_meta(meta)
    v = meta.get("format_version")
    if not keep_digests and isinstance(v, int) and v >= 2:
        meta["model_sha256"] = model_digest(meta)
    arrays["metadata"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays)
    return dst


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_round_trip_reproduces_predictions_exactly(tmp_path, synth, representation):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    tr = synth(labels, T=90, C=3, seed=22, as_trial=True)
    ro = Readout(representation, ridge=0.01).fit_labels(tr, None, "cross")
    path = ro.save(tmp_path / "model")        # no suffix added, written atomically
    assert path == tmp_path / "model" and path.is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["model"]
    back = Readout.load(path)
    assert np.array_equal(back.predict(tr), ro.predict(tr))
    assert back.representation == representation and back.ridge == 0.01
    assert back.scheme.labels == ro.scheme.labels and back.predict_labels(tr).labels == ro.predict_labels(tr).labels


def test_metadata_carries_provenance(tmp_path, fitted):
    ro, win = fitted
    ro.save(tmp_path / "m.npz")
    arrays, meta = read_model_file(tmp_path / "m.npz")
    assert meta["format"] == "s2l-readout" and meta["format_version"] == MODEL_FORMAT_VERSION
    assert meta["library_version"] == __version__
    assert dt.datetime.fromisoformat(meta["created_utc"]).tzinfo is not None
    assert meta["channels"] == ["bend0", "bend1", "bend2"] and meta["sample_rate"] == 100.0
    assert meta["window"] == {"window_s": 1.0, "delay_s": 0.05} and meta["n_frames"] == [100]
    assert meta["early"] == 0.35 and meta["late"] == 0.35 and meta["representation"] == "summary"
    assert meta["train"]["trial_ids"] == [w.trial_id for w in win]
    assert meta["train"]["data_sha256"] == ro.train_data_sha256 and len(ro.train_data_sha256) == 64
    assert meta["targets"]["labels"] == ["coor1", "coor2", "coor3", "coor4"]
    assert meta["feature_names"][:2] == ["bend0:mean", "bend0:std"]
    assert all(a.dtype != object for a in arrays.values())
    back = Readout.load(tmp_path / "m.npz")
    assert back.train_trial_ids == ro.train_trial_ids and back.window == ro.window
    assert back.metadata["n_features"] == 24


def test_load_checks_channels_and_sample_rate(tmp_path, fitted):
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")
    Readout.load(p, channels=["bend0", "bend1", "bend2"], sample_rate=100.0)
    with pytest.raises(ModelCompatibilityError, match=r"missing \['bend2'\].*unexpected \['bend9'\]"):
        Readout.load(p, channels=["bend0", "bend1", "bend9"])
    with pytest.raises(ModelCompatibilityError, match="3 channels expected, got 2"):
        Readout.load(p, channels=["bend0", "bend1"])
    with pytest.raises(ModelCompatibilityError, match="different order.*column 0"):
        Readout.load(p, channels=["bend1", "bend0", "bend2"])
    with pytest.raises(ModelCompatibilityError, match="trained at 100 Hz, stream is at 1000 Hz"):
        Readout.load(p, sample_rate=1000.0)
    with pytest.raises(ModelCompatibilityError) as e:      # both problems in one message
        Readout.load(p, channels=["x"], sample_rate=50.0)
    assert "channels" in str(e.value) and "50 Hz" in str(e.value)


def test_newer_format_version_is_refused(tmp_path, fitted):
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")
    q = _rewrite(p, tmp_path / "v99.npz", edit_meta=lambda m: m.update(format_version=99))
    with pytest.raises(ModelVersionError,
                       match=f"format version 99.*reads format version <= {MODEL_FORMAT_VERSION}.*upgrade"):
        Readout.load(q)
    r = _rewrite(p, tmp_path / "v0.npz", edit_meta=lambda m: m.update(format_version="1"))
    with pytest.raises(ModelVersionError, match="invalid format_version"):
        Readout.load(r)


def test_corrupt_and_foreign_files(tmp_path, fitted):
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")
    data = p.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.npz").write_bytes(b"not a model at all" * 10)
    np.save(tmp_path / "single.npy", np.zeros(3))
    for name, match in [("trunc.npz", "corrupt, truncated"), ("junk.npz", "is not a model file"),
                        ("single.npy", "single .npy array"), ("absent.npz", "no model file")]:
        with pytest.raises(ModelFileError, match=match):
            Readout.load(tmp_path / name)
    # a flipped byte anywhere must either be refused or be harmless (e.g. a zip timestamp)
    x = np.random.default_rng(0).normal(size=(1, 100, 3))
    refused = 0
    for pos in np.linspace(0, len(data) - 1, 40).astype(int):
        flipped = bytearray(data)
        flipped[pos] ^= 0xFF
        (tmp_path / "flip.npz").write_bytes(bytes(flipped))
        try:
            back = Readout.load(tmp_path / "flip.npz")
        except ModelFileError:
            refused += 1
            continue
        assert np.array_equal(back.predict(list(x), check_length=False), ro.predict(list(x), check_length=False))
    assert refused >= 30


def test_edited_missing_or_foreign_members(tmp_path, fitted):
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")

    def scale_coef(a):
        a["coef"] = a["coef"] * 2
    with pytest.raises(ModelFileError, match="'coef' does not match its checksum"):
        Readout.load(_rewrite(p, tmp_path / "edit.npz", edit_arrays=scale_coef, keep_digests=True))

    def drop(a):
        del a["scale"]
    with pytest.raises(ModelFileError, match=r"missing \['scale'\]"):
        Readout.load(_rewrite(p, tmp_path / "drop.npz", edit_arrays=drop))
    with pytest.raises(ModelFileError, match="is not 's2l-readout'"):
        Readout.load(_rewrite(p, tmp_path / "fmt.npz", edit_meta=lambda m: m.update(format="other")))
    with pytest.raises(ModelFileError, match="inconsistent model file.*'n_features' is 7"):
        Readout.load(_rewrite(p, tmp_path / "nf.npz", edit_meta=lambda m: m.update(n_features=7)))

    def extra(a):
        a["bonus"] = np.zeros(3)
    with pytest.raises(ModelFileError, match=r"does not have \(\['bonus'\]\)"):
        Readout.load(_rewrite(p, tmp_path / "extra.npz", edit_arrays=extra))

    def nan_coef(a):
        a["coef"] = np.full_like(a["coef"], np.nan)
    with pytest.raises(ModelFileError, match="non-finite"):
        Readout.load(_rewrite(p, tmp_path / "nan.npz", edit_arrays=nan_coef))


def test_pickled_member_is_never_unpickled(tmp_path):
    buf = io.BytesIO()
    np.save(buf, np.array([{"evil": 1}], dtype=object), allow_pickle=True)
    with zipfile.ZipFile(tmp_path / "pk.npz", "w") as z:
        z.writestr("metadata.npy", buf.getvalue())
    with pytest.raises(ModelFileError, match="missing"):
        Readout.load(tmp_path / "pk.npz")
    with zipfile.ZipFile(tmp_path / "pk2.npz", "w") as z:
        for n in ("coef", "mean", "scale", "active", "train_targets", "target_vectors", "metadata"):
            z.writestr(f"{n}.npy", buf.getvalue())
    with pytest.raises(ModelFileError, match="allow_pickle|Object arrays"):
        Readout.load(tmp_path / "pk2.npz")


def test_save_unfitted_and_fused_round_trip(tmp_path, synth):
    with pytest.raises(NotFittedError):
        Readout().save(tmp_path / "x.npz")
    labels = ["coor1", "coor2", "coor3", "coor4"] * 2
    cam = synth(labels, T=30, C=2, fs=30.0, seed=1, as_trial=True, sensing="cam")
    bend = synth(labels, T=100, C=3, fs=100.0, seed=2, as_trial=True, sensing="bend")
    fused = list(zip(cam, bend))
    for rep in ("summary", "raw"):
        ro = Readout(rep).fit_labels(fused, labels, "cross")
        back = Readout.load(ro.save(tmp_path / f"{rep}.npz"), sample_rate=[30.0, 100.0])
        assert np.array_equal(back.predict(fused), ro.predict(fused))
        with pytest.raises(ModelCompatibilityError, match=r"stream 1 \(bend\)"):
            back.predict([(cam[0], bend[0].replace(sample_rate=50.0))])
        with pytest.raises(ModelCompatibilityError, match="one sample rate per stream"):
            back.check_compatible(sample_rate=100.0)


# ----------------------------------------------------------------------- state export / import
FIXTURES = pathlib.Path(__file__).resolve().parents[1] / "fixtures"
#: the format 1 files the project wrote first, kept as the test of the format 1 reading rule
FORMAT1 = FIXTURES / "format1"


def _assert_same_state(a, b):
    assert sorted(a["arrays"]) == sorted(b["arrays"])
    for name, x in a["arrays"].items():
        y = b["arrays"][name]
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), name
    assert a["metadata"] == b["metadata"]


@pytest.mark.parametrize("representation", ["summary", "raw"])
def test_state_round_trip_without_a_file(synth, representation):
    labels = [f"coor{1 + i % 4}" for i in range(12)]
    tr = synth(labels, T=90, C=3, seed=23, as_trial=True)
    ro = Readout(representation, ridge=0.02).fit_labels(tr, None, "cross")
    state = ro.state()
    back = Readout.from_state(state)
    assert np.array_equal(back.predict(tr), ro.predict(tr))
    assert back.predict_labels(tr).labels == ro.predict_labels(tr).labels
    _assert_same_state(back.state(), state)
    assert json.loads(json.dumps(state["metadata"])) == state["metadata"]    # plain JSON values only
    state["arrays"]["coef"][:] = 0.0                                         # a copy, not the readout's own
    assert np.array_equal(ro.predict(tr), back.predict(tr))


def test_state_of_an_unfitted_or_inconsistent_readout(fitted):
    with pytest.raises(NotFittedError):
        Readout().state()
    state = fitted[0].state()
    state["metadata"]["n_features"] = 7
    with pytest.raises(S2LDataError, match="'n_features' is 7, but summary features of streams with "
                                           r"\[3\] channels are 24"):
        Readout.from_state(state)
    del state["arrays"]["scale"]
    with pytest.raises(S2LDataError, match="array 'scale' is missing"):
        Readout.from_state(state)
    with pytest.raises(S2LDataError, match="a readout state is"):
        Readout.from_state({"arrays": {}})


@pytest.mark.parametrize("name", ["live_readout.npz", "retrained.npz"])
def test_committed_model_files_load_and_save_back_unchanged(tmp_path, name):
    """The first committed model files (format 1, tests/fixtures/format1) are the format's
    contract: they load, their state is what the file holds, and saving that state again gives
    the same arrays and metadata, in the current format with its model checksum."""
    arrays, meta = read_model_file(FORMAT1 / name)
    assert meta["format_version"] == 1 and meta["model_sha256"] == model_digest(meta)
    ro = Readout.load(FORMAT1 / name)
    state = ro.state()
    # a format 1 file has no calibration and no moments: the state says so with null (and no
    # update in its lineage)
    _assert_same_state(state, {"arrays": arrays, "metadata": {k: meta.get(k, [] if k == "lineage" else None)
                                                              for k in state["metadata"]}})
    again_arrays, again_meta = read_model_file(ro.save(tmp_path / name))
    assert again_meta["format_version"] == MODEL_FORMAT_VERSION == 4
    assert again_meta["model_sha256"] == model_digest(again_meta) != meta["model_sha256"]
    same = {"saved_by_library_version": __version__, "format_version": MODEL_FORMAT_VERSION,
            "model_sha256": again_meta["model_sha256"], "calibration": None, "moments": None, "lineage": []}
    _assert_same_state({"arrays": again_arrays, "metadata": again_meta},
                       {"arrays": arrays, "metadata": {**meta, **same}})


# ------------------------------------------------------------- the model checksum, field checks
def _reverse_channels(m):
    """Reversed channel order, consistently in every field that lists the channels."""
    s = m["streams"][0]
    s["channels"] = s["channels"][::-1]
    m["channels"] = s["channels"]
    names = m["feature_names"]
    per = len(names) // len(s["channels"])
    m["feature_names"] = [n for c in range(len(s["channels"]))[::-1] for n in names[c * per:(c + 1) * per]]


@pytest.mark.parametrize("edit", [
    _reverse_channels,
    lambda m: m["window"].update(delay_s=0.5),
    lambda m: m["targets"].update(labels=m["targets"]["labels"][::-1]),
    lambda m: m["train"]["trial_ids"].reverse(),
    lambda m: m.update(created_utc="2020-01-01T00:00:00+00:00"),
    lambda m: m.update(note="an added field"),
], ids=["channel-order", "delay", "labels", "trial-ids", "created", "added-field"])
def test_every_metadata_field_is_covered_by_the_model_checksum(tmp_path, fitted, edit):
    """An edit of any metadata field, with the arrays (and their checksums) untouched, is
    refused: the checksum covers the whole metadata, not just the arrays."""
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")
    q = _rewrite(p, tmp_path / "edited.npz", edit_meta=edit, keep_digests=True)
    with pytest.raises(ModelFileError, match="metadata does not match its checksum.*corrupted or edited"):
        Readout.load(q)


def test_model_checksum_recipe_and_a_re_signed_edit(tmp_path, fitted):
    """model_sha256 is the documented recipe over the whole metadata; an edit that is re-signed
    loads, with another checksum (so another model id)."""
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")
    _, meta = read_model_file(p)
    assert meta["model_sha256"] == model_digest(meta) and len(meta["model_sha256"]) == 64
    q = _rewrite(p, tmp_path / "later.npz", edit_meta=lambda m: m["window"].update(delay_s=0.1))
    back = Readout.load(q)
    assert back.window.delay_s == 0.1 and back.metadata["model_sha256"] != meta["model_sha256"]


def test_version_1_file_is_read_with_its_rule_and_gets_a_model_checksum(tmp_path):
    """Format 1 checksummed only the arrays: its arrays are still verified, and the model
    checksum computed on reading differs for an edited file (the model id follows it)."""
    src = FORMAT1 / "live_readout.npz"
    _, meta = read_model_file(src)
    assert meta["format_version"] == 1 and meta["model_sha256"] == model_digest(meta)
    q = _rewrite(src, tmp_path / "v1-delay.npz", edit_meta=lambda m: m["window"].update(delay_s=0.25))
    edited = Readout.load(q)
    assert edited.window.delay_s == 0.25 and edited.metadata["model_sha256"] != meta["model_sha256"]

    def scale_coef(a):
        a["coef"] = a["coef"] * 2
    with pytest.raises(ModelFileError, match="'coef' does not match its checksum"):
        Readout.load(_rewrite(src, tmp_path / "v1-coef.npz", edit_arrays=scale_coef, keep_digests=True))


def _set(path, value):
    """An edit setting metadata field ``path`` ("streams.0.sample_rate") to ``value``."""
    def edit(m):
        *head, last = path.split(".")
        for k in head:
            m = m[int(k)] if isinstance(m, list) else m[k]
        m[int(last) if isinstance(m, list) else last] = value
    return edit


def _drop_last_channel(m):
    m["streams"][0]["channels"] = m["streams"][0]["channels"][:-1]
    m["channels"] = m["streams"][0]["channels"]


@pytest.mark.parametrize("edit, field, problem", [
    (_set("streams.0.sample_rate", 0.0), "streams[0].sample_rate", "finite number > 0, got 0.0"),
    (_set("streams.0.sample_rate", -1.0), "streams[0].sample_rate", "finite number > 0, got -1.0"),
    (_set("streams.0.sample_rate", float("inf")), "streams[0].sample_rate", "finite number > 0, got inf"),
    (_set("sample_rate", 50.0), "sample_rate", "is not the streams' rate"),
    (_drop_last_channel, "streams[0].channels", "has 2 names but the stream has n_channels=3"),
    (_set("streams.0.channels", ["bend0", "bend0", "bend2"]), "streams[0].channels", "repeats ['bend0']"),
    (_set("streams.0.n_channels", 4), "streams[0].channels", "has 3 names but the stream has n_channels=4"),
    (_set("channels", ["bend2", "bend1", "bend0"]), "channels", "is not the streams' channels"),
    (_set("feature_names", ["x"] * 24), "feature_names", "is not the list of summary feature names"),
    (_set("window.delay_s", -0.1), "window.delay_s", "finite number >= 0, got -0.1"),
    (_set("window.window_s", 0), "window.window_s", "finite number > 0, got 0"),
    (_set("window.window_s", float("nan")), "window.window_s", "finite number > 0, got nan"),
    (_set("ridge", -1.0), "ridge", "finite number >= 0, got -1.0"),
    (_set("early", 1.5), "early", "fraction in (0, 1], got 1.5"),
    (_set("representation", "fancy"), "representation", "must be one of ['summary', 'raw']"),
    (_set("n_frames", [0]), "n_frames[0]", "integer >= 1, got 0"),
    (_set("n_frames", [100, 100]), "n_frames", "one frame count per stream (1)"),
    (_set("n_frames", [1]), "n_frames[0]", "too short for early"),
    (_set("n_outputs", 3), "n_outputs", "gives 3, but array 'coef' has 2 outputs"),
    (_set("n_features", 25), "n_features", "is 25, but summary features of streams with [3] channels are 24"),
    (_set("targets.labels", ["coor1", "coor2", "coor3"]), "targets.labels",
     "gives 3, but array 'target_vectors' has 4 rows"),
    (_set("targets", None), "targets", "gives 0, but array 'target_vectors' has 4 rows"),
    (_set("targets.labels", ["coor1", "coor1", "coor3", "coor4"]), "targets.labels", "repeats ['coor1']"),
    (_set("targets.labels", []), "targets.labels", "is empty"),
    (_set("train.n_trials", 99), "train.trial_ids", "list of 99 trial ids"),
    (lambda m: m["train"].update(n_trials=11, trial_ids=m["train"]["trial_ids"][:11]), "train.n_trials",
     "gives 11, but array 'train_targets' has 12 rows"),
    (_set("train.trial_ids", ["a"]), "train.trial_ids", "list of 12 trial ids"),
    (_set("train.data_sha256", "xyz"), "train.data_sha256", "64 lowercase hex digits"),
    (_set("train.hash_recipe", ""), "train.hash_recipe", "non-empty string"),
    (_set("created_utc", "yesterday"), "created_utc", "ISO 8601 time"),
    (_set("library_version", 3), "library_version", "non-empty string, got 3"),
    (_set("n_features", True), "n_features", "integer >= 1, got True"),
    (lambda m: m.pop("streams"), "streams", "is missing"),
    (lambda m: m["train"].pop("data_sha256"), "train.data_sha256", "is missing"),
])
def test_load_checks_every_field_and_names_it(tmp_path, fitted, edit, field, problem):
    """A file whose checksums pass but whose metadata is out of range or inconsistent (a writer
    bug, or an edit re-signed) is refused with one error naming the field - never a readout
    that fails later with a numpy error."""
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")
    q = _rewrite(p, tmp_path / "bad.npz", edit_meta=edit)
    with pytest.raises(ModelFileError) as e:
        Readout.load(q)
    text = str(e.value)
    assert text.startswith(f"{q}: inconsistent model file (") and text.endswith("re-save it from the training run")
    assert (f"'{field}' " if not field.startswith("array") else f"{field} ") in text, text
    assert problem in text, text


def test_load_checks_the_arrays_against_the_constant_feature_rule(tmp_path, fitted):
    ro, _ = fitted
    p = ro.save(tmp_path / "m.npz")

    def weigh_inactive(a):
        a["active"] = a["active"].copy()
        a["active"][0] = False
    with pytest.raises(ModelFileError, match="constant-feature rule"):
        Readout.load(_rewrite(p, tmp_path / "const.npz", edit_arrays=weigh_inactive))

    def int_mean(a):
        a["mean"] = a["mean"].astype(np.int64)
    with pytest.raises(ModelFileError, match="array 'mean' must be floating point, got int64"):
        Readout.load(_rewrite(p, tmp_path / "int.npz", edit_arrays=int_mean))


def test_eleven_channel_names_for_96_features_are_refused_at_load(tmp_path):
    """The committed 12-channel summary readout with one channel name lost: refused when loaded
    (it used to load and fail in predict_one with a numpy broadcasting error)."""
    def eleven(m):
        m["streams"][0]["channels"] = m["streams"][0]["channels"][:11]
        m["channels"] = m["streams"][0]["channels"]
    q = _rewrite(FORMAT1 / "live_readout.npz", tmp_path / "eleven.npz", edit_meta=eleven)
    with pytest.raises(ModelFileError, match="'streams\\[0\\].channels' has 11 names but the stream has "
                                             "n_channels=12"):
        Readout.load(q)


def test_random_bytes_are_not_a_model_file(tmp_path):
    junk = tmp_path / "random.npz"
    junk.write_bytes(np.random.default_rng(5).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(ModelFileError) as e:
        Readout.load(junk)
    assert str(e.value) == (f"{junk} is not a model file (an s2l readout file is an .npz archive "
                            "written by Readout.save or s2l-train); check the path")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(ModelFileError, match="is not a model file"):
        Readout.load(tmp_path / "empty.npz")


def test_save_refuses_a_state_that_would_not_load(tmp_path, fitted):
    ro, _ = fitted
    ro.window = type(ro.window)(1.0, -0.05)   # a window starting before SHAKE_END
    with pytest.raises(S2LDataError, match="cannot save this readout: metadata field 'window.delay_s'"):
        ro.save(tmp_path / "m.npz")
    assert not any(tmp_path.iterdir())


def test_model_file_permissions_are_those_of_the_report(tmp_path, fitted):
    """Written atomically with the permissions of any new file (0666 less the umask), like
    s2l-train's JSON report - 0644 under umask 022, not mkstemp's 0600."""
    ro, _ = fitted
    old = os.umask(0o022)
    try:
        model = ro.save(tmp_path / "m.npz")
        report = tmp_path / "m.json"
        report.write_text("{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(model.stat().st_mode) == stat.S_IMODE(report.stat().st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "m.npz"]   # no temporary left


# ------------------------------------------------------------- the calibration (format 3)
@pytest.fixture
def calibrated(synth):
    labels = [f"coor{1 + i % 4}" for i in range(24)]
    tr = synth(labels, T=120, C=3, fs=100.0, seed=23, as_trial=True, noise=0.4)
    ro = Readout("raw").fit_labels(tr, None, "cross")
    return ro.calibrate(tr, balanced_loo(tr, None, "cross", representation="raw")), tr


def test_a_calibrated_readout_round_trips_its_confidence_and_ood_model(tmp_path, calibrated):
    ro, tr = calibrated
    back = Readout.load(ro.save(tmp_path / "cal.npz"))
    assert back.metadata["format_version"] == 4
    assert back.metadata["calibration"] == {"level": 0.9, "false_alarm": pytest.approx(0.05),
                                            "protocol": "balanced_loo", "n_scores": 24}
    assert np.array_equal(back.calibration.scores, ro.calibration.scores)
    for t in tr[:4]:
        dec = ro.decode(ro.predict([t]))
        a, b = ro.assess(t, dec.distances[0], dec.candidates), back.assess(t, dec.distances[0], dec.candidates)
        assert a == b and a.calibrated and 0 <= a.confidence < 1 and np.isfinite(a.ood_score)


def test_an_uncalibrated_readout_assesses_nothing(fitted):
    ro, win = fitted
    dec = ro.decode(ro.predict(win[:1]))
    a = ro.assess(win[0], dec.distances[0], dec.candidates)
    assert not a.calibrated and a.prediction_set == () and not a.ood


def test_refitting_drops_the_calibration(calibrated):
    ro, tr = calibrated
    ro.fit_labels(tr[:12], None, "cross")
    assert ro.calibration is None and ro.state()["metadata"]["calibration"] is None


def test_part_of_a_calibration_or_one_in_an_old_format_is_refused(tmp_path, calibrated):
    ro, _ = calibrated
    p = ro.save(tmp_path / "cal.npz")
    with pytest.raises(ModelFileError, match="only part of a readout's calibration"):
        Readout.load(_rewrite(p, tmp_path / "part.npz", edit_arrays=lambda a: a.pop("novelty_precision")))
    with pytest.raises(ModelFileError, match="format version 2 has no calibration arrays"):
        Readout.load(_rewrite(p, tmp_path / "v2.npz", edit_meta=lambda m: m.update(format_version=2)))
    with pytest.raises(ModelFileError, match="'calibration' is null, but the calibration arrays"):
        Readout.load(_rewrite(p, tmp_path / "null.npz", edit_meta=lambda m: m.update(calibration=None)))
    with pytest.raises(ModelFileError, match="conformal_scores"):
        Readout.load(_rewrite(p, tmp_path / "unsorted.npz",
                              edit_arrays=lambda a: a.update(conformal_scores=a["conformal_scores"][::-1].copy())))
    with pytest.raises(ModelFileError, match="calibration.level"):
        Readout.load(_rewrite(p, tmp_path / "lvl.npz",
                              edit_meta=lambda m: m["calibration"].update(level=1.5)))
