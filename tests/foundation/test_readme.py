"""The README's name tables are the code's (s2l_common.topics), row for row: topics (type, QoS,
rate, frame), the QoS kinds, and the services and actions."""
from __future__ import annotations

import pathlib
import re

import pytest

s2l_topics = pytest.importorskip("s2l_common.topics", reason="run with `make test`")

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def _readme_rows(columns: int) -> dict:
    """Table rows whose first cell is a `/name`, with `columns` cells in all."""
    rows = {}
    for line in README.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == columns and re.fullmatch(r"`/[^`]+`", cells[0]):
            rows[cells[0].strip("`")] = tuple(c.strip("`") if c.startswith("`") else c for c in cells[1:])
    return rows


def test_readme_topic_table_matches_code():
    expected = {t.name: (t.type, t.qos, t.rate, t.frame_id or "—")
                for t in [*s2l_topics.TOPICS.values(), s2l_topics.DIAGNOSTICS, s2l_topics.CLOCK]}
    assert _readme_rows(5) == expected


def test_readme_services_and_actions_table_matches_code():
    expected = {x.name: (x.type, x.server, x.description)
                for x in [*s2l_topics.ACTIONS.values(), *s2l_topics.SERVICES.values()]}
    assert _readme_rows(4) == expected


def test_readme_names_every_qos_kind_and_frame():
    text = " ".join(README.read_text().split())
    for kind, words in s2l_topics.QOS_DESCRIPTIONS.items():
        assert f"**{kind}** = {words}" in text
    for frame in {t.frame_id for t in s2l_topics.TOPICS.values() if t.frame_id}:
        assert frame in s2l_topics.FRAMES and f"`{frame}` " in text, frame


def test_every_topic_type_resolves():
    from s2l_tasks.playback import message_class

    for topic in [*s2l_topics.TOPICS.values(), s2l_topics.DIAGNOSTICS, s2l_topics.CLOCK]:
        assert message_class(topic.type).__name__ == topic.type.split("/")[-1]
        s2l_topics.qos_profile(topic.name)  # every QoS kind is defined
        assert s2l_topics.qos_profile(topic.relative) == s2l_topics.qos_profile(topic.name)


def test_unknown_qos_kind_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown QoS kind"):
        s2l_topics.qos_profile("/s2l/nope")
    with pytest.raises(KeyError, match="not a topic of s2l_common.topics"):
        s2l_topics.topic("bending/rwa")
