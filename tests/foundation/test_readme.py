"""The README's topic table is the code's topic table (s2l_topics), row for row."""
from __future__ import annotations

import pathlib
import re

import pytest

s2l_topics = pytest.importorskip("s2l_common.topics", reason="run with `make test`")

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def _readme_rows():
    rows = {}
    for line in README.read_text().splitlines():
        m = re.match(r"\|\s*`(/[^`]+)`\s*\|\s*`([^`]+)`\s*\|\s*(\w+)\s*\|\s*([^|]+?)\s*\|$", line)
        if m:
            rows[m.group(1)] = (m.group(2), m.group(3), m.group(4))
    return rows


def test_readme_topic_table_matches_code():
    expected = {t.name: (t.type, t.qos, t.rate)
                for t in [*s2l_topics.TOPICS.values(), s2l_topics.DIAGNOSTICS, s2l_topics.CLOCK]}
    assert _readme_rows() == expected


def test_every_topic_type_resolves():
    import importlib

    for topic in [*s2l_topics.TOPICS.values(), s2l_topics.DIAGNOSTICS, s2l_topics.CLOCK]:
        pkg, kind, name = topic.type.split("/")
        assert hasattr(importlib.import_module(f"{pkg}.{kind}"), name), topic.type
        s2l_topics.qos_profile(topic.name)  # every QoS kind is defined


def test_unknown_qos_kind_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown QoS kind"):
        s2l_topics.qos_profile("/s2l/nope")
