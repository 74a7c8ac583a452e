"""Properties of read_label_file at its input boundary: whatever a label override file holds
(random bytes, random YAML / JSON documents, edited valid ones, CSV files with random columns
and cells), it is either read as a valid mapping or refused with LabelFileError in one line.

A valid mapping: trial id (non-empty text) -> a non-empty subset of label (text or an integer
bar offset), container (text) and payload_mass_g (a finite number >= 0).
"""
from __future__ import annotations

import csv
import io
import json
import math

import pytest
import yaml
from hypothesis import example, given, strategies as st

from mutations import byte_edits, damage, edited_document, examples, one_line, values
from s2l_inference.offline.errors import LabelFileError
from s2l_inference.offline.label_files import read_label_file

SUFFIXES = (".csv", ".yaml", ".yml", ".json", ".txt")

VALID_YAML = {"trials": [{"trial_id": "T-000", "label": "coor1", "container": "cross", "payload_mass_g": 100},
                         {"trial_id": "T-001", "label": "+3"}]}
VALID_MAPPING = {"T-000": "coor2", "bag:T-001": {"label": -2, "payload_mass_g": 60.0}}
VALID_CSV = "trial_id,label,container,payload_mass_g\nT-000,coor1,cross,100\nT-001,+3,bar,60\n"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("labels")


def read_or_refuse(path):
    """read_label_file(path) checked to be a valid mapping, or None after a one-line LabelFileError."""
    try:
        out = read_label_file(path)
    except LabelFileError as exc:
        assert one_line(str(exc)), f"a message of more than one line: {exc!r}"
        return None
    assert isinstance(out, dict)
    for tid, entry in out.items():
        assert isinstance(tid, str) and tid.strip() == tid and tid, repr(tid)
        assert isinstance(entry, dict) and entry and set(entry) <= {"label", "container", "payload_mass_g"}, entry
        if "label" in entry:
            lab = entry["label"]
            assert (isinstance(lab, str) and lab.strip() == lab and lab) or (
                isinstance(lab, int) and not isinstance(lab, bool)), f"{tid}: label {lab!r}"
        if "container" in entry:
            assert isinstance(entry["container"], str), f"{tid}: container {entry['container']!r}"
        if "payload_mass_g" in entry:
            m = entry["payload_mass_g"]
            assert isinstance(m, float) and math.isfinite(m) and m >= 0, f"{tid}: mass {m!r}"
    return out


def _file(folder, suffix, content):
    p = folder / f"labels{suffix}"
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8", errors="surrogatepass")
    return p


@examples(150)
@given(suffix=st.sampled_from(SUFFIXES), blob=st.one_of(
    st.binary(max_size=300),
    st.tuples(st.sampled_from([VALID_CSV, yaml.safe_dump(VALID_YAML), json.dumps(VALID_MAPPING)]), byte_edits).map(
        lambda v: damage(v[0].encode(), v[1]))))
@example(suffix=".yaml", blob=b"T-000: \xff\xfe")    # found: not UTF-8 (UnicodeDecodeError)
@example(suffix=".csv", blob=b"trial_id,label\nT-000,\xe9\n")
@example(suffix=".yaml", blob=b"T-000: [coor1\nT-001: coor2")  # found: PyYAML's message spans 7 lines
def test_any_bytes_are_read_or_refused_in_one_line(folder, suffix, blob):
    read_or_refuse(_file(folder, suffix, blob))


@examples(200)
@given(suffix=st.sampled_from([".yaml", ".json"]), doc=st.one_of(
    values, edited_document(VALID_YAML), edited_document(VALID_MAPPING),
    st.dictionaries(st.text(max_size=8), values, max_size=4)))
@example(suffix=".yaml", doc={"T-000": {"label": "coor1", "payload_mass_g": "nan"}})   # found: a NaN mass
@example(suffix=".yaml", doc={"T-000": [1, 2]})                                   # found: a list as label
@example(suffix=".yaml", doc={"0": False})                                          # found: a bool as label
def test_any_document_is_read_or_refused_in_one_line(folder, suffix, doc):
    try:
        text = json.dumps(doc) if suffix == ".json" else yaml.safe_dump(doc, allow_unicode=True)
    except (ValueError, TypeError):
        return
    read_or_refuse(_file(folder, suffix, text))


columns = st.sampled_from(["trial_id", "label", "container", "payload_mass_g", " label ", "trial_id", "", "x"])
cells = st.one_of(st.text(max_size=12), st.sampled_from(["coor1", "+3", "-2", "nan", "inf", "-5", "1e400", ""]))


@examples(150)
@given(header=st.lists(columns, min_size=0, max_size=6), rows=st.lists(st.lists(cells, max_size=7), max_size=5))
def test_any_csv_table_is_read_or_refused_in_one_line(folder, header, rows):
    out = io.StringIO()
    w = csv.writer(out)
    w.writerow(header)
    w.writerows(rows)
    read_or_refuse(_file(folder, ".csv", out.getvalue()))


def test_valid_files_give_their_entries(folder):
    """The files the properties damage are valid to begin with (so the properties can fail)."""
    assert read_or_refuse(_file(folder, ".csv", VALID_CSV)) == {
        "T-000": {"label": "coor1", "container": "cross", "payload_mass_g": 100.0},
        "T-001": {"label": "+3", "container": "bar", "payload_mass_g": 60.0}}
    assert read_or_refuse(_file(folder, ".yaml", yaml.safe_dump(VALID_YAML))) == {
        "T-000": {"label": "coor1", "container": "cross", "payload_mass_g": 100.0}, "T-001": {"label": "+3"}}
    assert read_or_refuse(_file(folder, ".json", json.dumps(VALID_MAPPING))) == {
        "T-000": {"label": "coor2"}, "bag:T-001": {"label": -2, "payload_mass_g": 60.0}}
