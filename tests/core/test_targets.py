"""Target schemes, nearest-target decoding, target files."""

import json

import numpy as np
import pytest

from s2l_inference.core import (
    LabelError,
    S2LConfigError,
    as_scheme,
    bar_label,
    bar_scheme,
    cross_scheme,
    decode_nearest,
    load_targets,
)


def test_cross_scheme_matches_paper():
    s = cross_scheme()
    assert s.labels == ("coor1", "coor2", "coor3", "coor4")
    np.testing.assert_array_equal(s.vectors, [[1, 0], [0, 1], [-1, 0], [0, -1]])


def test_bar_scheme_labels_and_vectors():
    s = bar_scheme()
    assert s.labels == ("-4", "-3", "-2", "-1", "0", "+1", "+2", "+3", "+4")
    np.testing.assert_array_equal(s.vectors[:, 0], np.arange(-4, 5))
    np.testing.assert_array_equal(s.vectors[:, 1], 0)
    assert [bar_label(o) for o in (-2, 0, 3)] == ["-2", "0", "+3"]
    assert s.resolve(2) == "+2" and s.resolve(-3) == "-3" and s.resolve(0) == "0" and s.resolve("+4") == "+4"
    assert s.resolve(np.int64(1)) == "+1" and s.resolve(2.0) == "+2"


def test_decoding_uses_only_the_candidate_set_and_reports_margin():
    s = bar_scheme()
    d = s.decode([[0.4, 0.0], [-2.9, 0.1]], candidates=["-3", "-2", "+2", "+3"])
    assert d.labels == ("+2", "-3")
    assert d.candidates == ("-3", "-2", "+2", "+3")
    assert d.margin[0] == pytest.approx(abs(0.4 + 2) - abs(0.4 - 2))   # 2nd nearest is -2, not +3
    assert d.distances.shape == (2, 4)
    assert s.decode([[0.4, 0.0]]).labels == ("0",)        # full grid without a candidate set


def test_ties_go_to_first_candidate_and_single_candidate_margin_is_inf():
    d = cross_scheme().decode([[0.0, 0.0]])
    assert d.labels == ("coor1",) and d.margin[0] == 0.0
    d1 = cross_scheme().decode([[0.3, 0.3]], candidates=["coor2"])
    assert d1.labels == ("coor2",) and np.isinf(d1.margin[0])
    d2 = decode_nearest([[2.0]], [[0.0], [3.0]], ["a", "b"])
    assert d2.labels == ("b",) and d2.margin[0] == pytest.approx(1.0)


def test_unknown_labels_and_candidates():
    with pytest.raises(LabelError, match=r"'coor5'.*known labels: coor1, coor2"):
        cross_scheme().resolve("coor5")
    with pytest.raises(LabelError, match="'\\+5'"):
        bar_scheme().decode([[0, 0]], candidates=["+5"])
    with pytest.raises(LabelError, match="empty"):
        bar_scheme().subset([])


def test_load_yaml_mapping_list_and_builtin(tmp_path):
    p = tmp_path / "grid.yaml"
    p.write_text("name: grid\ntargets:\n  left: [-1, 0]\n  right: [1, 0]\n  up: [0, 2.5]\n")
    s = load_targets(p)
    assert s.name == "grid" and s.labels == ("left", "right", "up")
    np.testing.assert_array_equal(s.vector("up"), [0, 2.5])
    q = tmp_path / "list.yml"
    q.write_text("targets:\n  - {label: a, vector: 1}\n  - {label: b, vector: -1}\n")
    s2 = load_targets(q)
    assert s2.name == "list" and s2.dim == 1 and s2.vector("b")[0] == -1
    r = tmp_path / "bar.yaml"
    r.write_text("scheme: bar\noffsets: [-3, -1, 1, 3]\n")
    assert load_targets(r).labels == ("-3", "-1", "+1", "+3")
    y = tmp_path / "offsets.yaml"
    y.write_text("targets:\n  -2: [-2, 0]\n  +2: [2, 0]\n")   # YAML integer keys are bar offsets
    assert load_targets(y).labels == ("-2", "+2")


def test_load_json(tmp_path):
    p = tmp_path / "t.json"
    p.write_text(json.dumps({"targets": {"x": [1, 2, 3], "y": [3, 2, 1]}}))
    s = load_targets(p)
    assert s.dim == 3 and s.labels == ("x", "y")
    assert as_scheme(str(p)).labels == ("x", "y")
    assert as_scheme({"p": [1.0], "q": [2.0]}).labels == ("p", "q")


@pytest.mark.parametrize("text, match", [
    ("targets:\n  a: [1, 0]\n  a: [0, 1]\n", "duplicate key 'a'"),
    ("targets:\n  a: [1, 0]\n  b: [1, 0]\n", "share one target vector"),
    ("targets:\n  a: [1, 0]\n  b: [1]\n", "same length"),
    ("targets:\n  a: [x, 0]\n", "not numeric"),
    ("targets: [1, 2\n", "not valid YAML"),
    ("labels: [a]\n", "no 'targets'"),
    ("targets: {}\n", "no targets"),
    ("scheme: hex\n", "unknown built-in"),
    ("!!python/object/apply:os.system ['echo hi']\n", "not valid YAML"),
])
def test_bad_target_files(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(S2LConfigError, match=match):
        load_targets(p)


def test_missing_target_file(tmp_path):
    with pytest.raises(S2LConfigError, match="cannot read"):
        load_targets(tmp_path / "nope.yaml")
    p = tmp_path / "d.json"
    p.write_text('{"targets": {"a": [1], "a": [2]}}')
    with pytest.raises(S2LConfigError, match="duplicate"):
        load_targets(p)
