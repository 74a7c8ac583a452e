"""Properties of Readout.load at its input boundary: model files damaged byte by byte, with
metadata fields edited (signed again or not), with arrays replaced, and format 1 files edited.

Whatever the file holds, Readout.load either returns a readout or raises ModelFileError (or its
subclasses) with a one-line message, never another exception. A readout it returns from a
file whose checksum was not signed again is the saved model itself (same metadata, same arrays);
one whose metadata differs from the saved model's has another model checksum (so another model
id in the inference node), and it predicts finite outputs or refuses the trial with an S2LError.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from model_checksums import array_digest, members, model_digest
from mutations import byte_edits, damage, edited_document, examples, numbers, one_line
from s2l_inference.core import ModelFileError, Readout, S2LError, Trial, window_trials

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


def _trials(n=12, T=130, C=3, fs=100.0, seed=21):
    """Damped ringdowns whose offsets and frequencies depend on the cross label."""
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fs
    out = []
    for i in range(n):
        lab = f"coor{1 + i % 4}"
        c = 1 + i % 4
        x = (0.2 * c * np.arange(1, C + 1) + np.exp(-t[:, None] / 0.8)
             * np.sin(2 * np.pi * (2 + 0.3 * c) * t[:, None] + np.arange(C)) + 0.05 * rng.normal(size=(T, C)))
        out.append(Trial(x, fs, tuple(f"bend{j}" for j in range(C)), trial_id=f"t{i:03d}", sensing="bend",
                         label=lab, shake_end_s=0.2))
    return window_trials(out, window_s=1.0, delay_s=0.05)


class Saved(tuple):
    def __repr__(self) -> str:      # hypothesis prints the fixture with a failing example
        return f"<model file {self[0]}>"


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A saved summary readout: (path, its bytes, arrays, metadata, the training windows)."""
    win = _trials()
    ro = Readout("summary").fit_labels(win, None, "cross")
    path = ro.save(tmp_path_factory.mktemp("model") / "m.npz")
    arrays, meta = members(path)
    return Saved((path, path.read_bytes(), arrays, meta, win))


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """One file the examples overwrite (a function-scoped tmp_path would be shared anyway)."""
    return tmp_path_factory.mktemp("edited") / "m.npz"


def _write(dst, arrays, meta, *, sign_arrays: bool, sign_model: bool):
    """A model file as a writer would leave it: the checksums signed again, or not."""
    meta = json.loads(json.dumps(meta))
    if sign_arrays and isinstance(meta, dict):
        meta["arrays_sha256"] = {k: array_digest(v) for k, v in arrays.items()}
    if sign_model and isinstance(meta, dict):
        meta["model_sha256"] = model_digest(meta)
    blob = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(dst, "wb") as fh:
        np.savez(fh, **arrays, metadata=blob)
    return meta


def load_or_refuse(path):
    """Readout.load(path), or None after a ModelFileError with a one-line message."""
    try:
        return Readout.load(path)
    except ModelFileError as exc:
        assert one_line(str(exc)), f"a message of more than one line: {exc}"
        return None


def _same_model(ro, arrays, meta):
    assert ro.metadata == meta, "a model with other metadata than the saved one"
    state = ro.state()["arrays"]
    for k, a in arrays.items():
        np.testing.assert_array_equal(state[k], a, err_msg=k)


def _predicts(ro, win):
    try:
        y = ro.predict(win)
    except S2LError:
        return
    assert np.isfinite(y).all(), "a loaded readout predicts non-finite outputs"


@examples(200)
@given(edits=byte_edits)
def test_damaged_model_file_loads_the_saved_model_or_is_refused_in_one_line(saved, scratch, edits):
    path, blob, arrays, meta, _ = saved
    scratch.write_bytes(damage(blob, edits))
    ro = load_or_refuse(scratch)
    if ro is not None:
        _same_model(ro, arrays, meta)


@examples(200)
@given(data=st.data(), sign=st.sampled_from(["none", "arrays", "both"]))
def test_edited_metadata_is_refused_or_is_another_model(saved, scratch, data, sign):
    path, blob, arrays, meta, win = saved
    edited = data.draw(edited_document(meta))
    written = _write(scratch, arrays, edited, sign_arrays=sign != "none", sign_model=sign == "both")
    ro = load_or_refuse(scratch)
    if ro is None:
        return
    if sign != "both" or written == meta:
        _same_model(ro, arrays, meta)
    else:
        assert ro.metadata == written
        assert ro.metadata["model_sha256"] != meta["model_sha256"], "another model under the same model id"
    _predicts(ro, win)


def _edit_array(draw, a):
    op = draw(st.sampled_from(["value", "shape", "dtype", "empty"]))
    if op == "value" and a.size:
        a = a.copy()
        flat = a.reshape(-1)
        v = draw(numbers)
        try:
            flat[draw(st.integers(0, a.size - 1))] = v
        except (OverflowError, ValueError, TypeError):
            pass
        return a
    if op == "shape":
        return a.reshape(-1) if a.ndim > 1 else a.reshape(1, -1)
    if op == "dtype":
        return a.astype(draw(st.sampled_from([np.float32, np.int64, np.bool_, np.complex128, np.uint8])))
    return a[:0]


@examples(150)
@given(data=st.data())
def test_arrays_replaced_and_signed_again_are_refused_or_predict_finite(saved, scratch, data):
    path, blob, arrays, meta, win = saved
    new = dict(arrays)
    for name in data.draw(st.lists(st.sampled_from(sorted(arrays)), min_size=1, max_size=3, unique=True)):
        new[name] = _edit_array(data.draw, arrays[name])
    _write(scratch, new, meta, sign_arrays=True, sign_model=True)
    ro = load_or_refuse(scratch)
    if ro is not None:
        _predicts(ro, win)


@examples(100)
@given(data=st.data())
def test_edited_format_1_file_gets_another_model_checksum(scratch, data):
    """Format 1 files carry no model checksum: an edited one that loads must get another."""
    arrays, meta = members(FIXTURES / "format1" / "live_readout.npz")
    original = Readout.load(FIXTURES / "format1" / "live_readout.npz").metadata["model_sha256"]
    edited = data.draw(edited_document(meta))
    written = _write(scratch, arrays, edited, sign_arrays=False, sign_model=False)
    ro = load_or_refuse(scratch)
    if ro is not None and isinstance(written, dict) and written != meta:
        assert ro.metadata["model_sha256"] != original, "an edited format 1 file under the original's model id"


@pytest.mark.parametrize("field, value", [
    ("ridge", 10**400), ("early", 10**400), ("window.window_s", 10**400), ("window.delay_s", -10**400),
    ("streams.0.sample_rate", 10**400), ("n_frames", [10**400]), ("n_features", 10**400),
    ("n_outputs", 10**400), ("train.n_trials", 10**400), ("streams.0.n_channels", 10**400),
], ids=lambda v: v if isinstance(v, str) else "10**400")
def test_numbers_no_float_can_hold_are_refused_in_one_line(saved, scratch, field, value):
    """Found by the metadata property: JSON integers have no size limit, and a re-signed file
    with ridge = 10**400 made Readout.load raise OverflowError (math.isfinite of the integer)."""
    path, blob, arrays, meta, win = saved
    edited = json.loads(json.dumps(meta))
    *head, last = field.split(".")
    node = edited
    for k in head:
        node = node[int(k)] if isinstance(node, list) else node[k]
    node[int(last) if isinstance(node, list) else last] = value
    _write(scratch, arrays, edited, sign_arrays=True, sign_model=True)
    with pytest.raises(ModelFileError) as e:
        Readout.load(scratch)
    assert one_line(str(e.value)) and "inconsistent model file" in str(e.value)


def test_weights_that_overflow_give_no_output(saved, scratch):
    """Found by the array property: a re-signed file with a weight of 1.29e308 (finite, so it
    loads) made predict return inf; the readout refuses to give a non-finite output."""
    path, blob, arrays, meta, win = saved
    coef = arrays["coef"].copy()
    coef.reshape(-1)[2] = 1.2899587898468897e308
    _write(scratch, dict(arrays, coef=coef), meta, sign_arrays=True, sign_model=True)
    ro = Readout.load(scratch)
    with pytest.raises(S2LError, match="output is not finite"):
        ro.predict(win)
    z = (ro.features(win)[:, 0] - ro.params.mean[0]) / ro.params.scale[0]
    with pytest.raises(S2LError, match="output is not finite"):
        ro.predict_one(win[int(np.abs(z).argmax())])
