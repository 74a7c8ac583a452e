"""Hypothesis strategies shared by the property tests of the input boundaries: damaged bytes,
edited documents (JSON / YAML), and the example budget of a property.

A property says how many examples it is worth relative to the others (``examples(n)``); the
hypothesis profile (tests/conftest.py, ``S2L_HYPOTHESIS_PROFILE``) scales all of them: "s2l"
(``make test``) runs ``n``, "thorough" (``make bench``) ten times as many.
"""
from __future__ import annotations

import copy
import math
from typing import Any

from hypothesis import Phase, settings, strategies as st


def examples(n: int, *, shrink: bool = True) -> settings:
    """Settings running ``n`` examples under the "s2l" profile (scaled by the current one).

    ``shrink=False`` reports a failing example as found, without minimising it: for a property
    expected to fail until another branch is merged (minimising a failing bag takes minutes).
    """
    phases = None if shrink else [Phase.explicit, Phase.reuse, Phase.generate]
    return settings(max_examples=max(1, n * settings.default.max_examples // 100),
                    **({"phases": phases} if phases else {}))


def one_line(text: str) -> bool:
    """A message printed as one line: not empty, no line break."""
    return bool(text.strip()) and "\n" not in text.strip() and "\r" not in text


# -- bytes -------------------------------------------------------------------------------------

#: one edit of a byte string: (what, where as a fraction of the length, a number, bytes)
byte_edit = st.tuples(st.sampled_from(["truncate", "flip", "overwrite", "insert", "delete", "repeat"]),
                      st.floats(0.0, 1.0), st.integers(0, 255), st.binary(min_size=1, max_size=32))

#: 1..3 edits (what a bad disk, a killed copy or a hand edit leaves); apply with damage()
byte_edits = st.lists(byte_edit, min_size=1, max_size=3)


def damage(blob: bytes, edits) -> bytes:
    """``blob`` after ``edits`` (:data:`byte_edits`): truncated, a bit flipped, bytes overwritten,
    inserted, deleted, or a range repeated. Drawn as edits, not as bytes, so that a failing
    example prints short."""
    out = bytearray(blob)
    for op, where, k, junk in edits:
        n = len(out)
        at = min(int(where * n), max(n - 1, 0))
        if op == "truncate":
            del out[at:]
        elif op == "flip" and n:
            out[at] ^= 1 << (k % 8)
        elif op == "overwrite" and n:
            out[at:at + len(junk)] = junk
        elif op == "insert":
            out[at:at] = junk
        elif op == "delete":
            del out[at:at + k + 1]
        elif op == "repeat" and n:
            out[at:at] = out[at:at + 4 * k + 1]
    return bytes(out)


# -- documents ---------------------------------------------------------------------------------

#: numbers a field may be edited to: the edges (0, -1, huge, NaN, inf) and arbitrary ones
numbers = st.one_of(
    st.sampled_from([0, 1, -1, 2**31, 2**63, 2**64 + 1, -2**63 - 1, 0.5, -0.0, 1e300,
                     math.nan, math.inf, -math.inf]),
    st.integers(), st.floats(allow_nan=True, allow_infinity=True))

#: scalars of JSON / YAML documents
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=20))

#: arbitrary JSON / YAML values (nested lists and mappings of scalars)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=10), inner, max_size=4)), max_leaves=8)


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every position in a nested document (the root is ``()``), depth first."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


def _get(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


@st.composite
def edited_document(draw, doc: Any, max_edits: int = 3) -> Any:
    """A deep copy of ``doc`` with 1..max_edits edits at random positions: a value replaced
    (by an arbitrary value, a number at an edge, or the same value as text / in a list), a key
    or list item removed, a key added, a list item repeated, a container emptied."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, max_edits))):
        path = draw(st.sampled_from(_paths(doc)))
        node = _get(doc, path)
        op = draw(st.sampled_from(["replace", "number", "retype", "delete", "add", "repeat", "empty"]))
        if op == "replace":
            new = draw(values)
        elif op == "number":
            new = draw(numbers)
        elif op == "retype":
            new = draw(st.sampled_from([str(node), [node], {"value": node}, None]))
        elif op == "add" and isinstance(node, dict):
            node[draw(st.text(max_size=10))] = draw(values)
            continue
        elif op == "repeat" and isinstance(node, list) and node:
            node.insert(draw(st.integers(0, len(node))), copy.deepcopy(draw(st.sampled_from(node))))
            continue
        elif op == "empty" and isinstance(node, (dict, list)):
            node.clear()
            continue
        elif op == "delete" and path:
            parent = _get(doc, path[:-1])
            del parent[path[-1]]
            continue
        else:
            new = draw(values)
        if not path:
            doc = new
        else:
            _get(doc, path[:-1])[path[-1]] = new
    return doc


__all__ = ["examples", "one_line", "byte_edit", "byte_edits", "damage", "numbers", "scalars", "values",
           "edited_document"]
