"""Target schemes and nearest-target decoding (paper Sec. 2.3).

A scheme maps labels to target vectors ``c``. Built in:

* ``cross``: coor1..coor4 -> [1,0], [0,1], [-1,0], [0,-1] (Task I);
* ``bar``: "-4".."+4" -> [o, 0] for integer offsets o (Task II/III, Figure 6A).

Custom schemes come from YAML or JSON (parsed with safe loaders only: a target file can never
execute code)::

    name: my-grid            # optional; default: the file name
    targets:                 # label -> vector (a scalar means a 1-D target)
      left:  [-1.0, 0.0]
      right: [1.0, 0.0]

or ``targets: [{label: left, vector: [-1, 0]}, ...]``, or ``{scheme: bar, offsets: [-3, 3]}``
for a built-in. Duplicate labels are rejected (plain YAML would silently keep the last one).

Decoding picks the nearest target (Euclidean) among a candidate set chosen by the protocol; ties
go to the candidate listed first. The margin is (2nd-nearest distance - nearest distance); it is
``inf`` when only one candidate is allowed.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from s2l_common.labels import CROSS_LABELS, bar_label  # the labels' one home (plain Python)

from .errors import LabelError, S2LConfigError


@dataclass(frozen=True, eq=False)
class Decoding:
    """Nearest-target decoding of N outputs against a candidate set."""

    labels: tuple[str, ...]          # decoded label per output
    index: np.ndarray                # (N,) index into ``candidates``
    distances: np.ndarray            # (N, K) distance to every candidate
    margin: np.ndarray               # (N,) second-nearest minus nearest
    candidates: tuple[str, ...]


def decode_nearest(outputs: Any, vectors: Any, labels: Sequence[str]) -> Decoding:
    """``argmin_k ||y - c_k||_2`` for every row of ``outputs`` (N, k) against ``vectors`` (K, k)."""
    y = np.atleast_2d(np.asarray(outputs, dtype=np.float64))
    c = np.atleast_2d(np.asarray(vectors, dtype=np.float64))
    if y.shape[1] != c.shape[1]:
        raise S2LConfigError(
            f"outputs have {y.shape[1]} components but targets have {c.shape[1]}; decode with the "
            "scheme the readout was trained on")
    dist = np.sqrt(((y[:, None, :] - c[None, :, :]) ** 2).sum(axis=2))
    idx = np.argmin(dist, axis=1)
    if c.shape[0] > 1:
        part = np.partition(dist, 1, axis=1)
        margin = part[:, 1] - part[:, 0]
    else:
        margin = np.full(y.shape[0], np.inf)
    labels = tuple(labels)
    return Decoding(tuple(labels[i] for i in idx), idx, dist, margin, labels)


@dataclass(frozen=True, eq=False)
class TargetScheme:
    """Labels and their target vectors (``vectors[i]`` belongs to ``labels[i]``)."""

    name: str
    labels: tuple[str, ...]
    vectors: np.ndarray

    def __post_init__(self) -> None:
        labels = tuple(str(l) for l in self.labels)
        v = np.asarray(self.vectors, dtype=np.float64)
        if v.ndim == 1:
            v = v[:, None]
        if len(labels) == 0:
            raise S2LConfigError(f"target scheme '{self.name}' defines no targets")
        if v.ndim != 2 or v.shape[0] != len(labels) or v.shape[1] == 0:
            raise S2LConfigError(
                f"target scheme '{self.name}': {len(labels)} labels but vectors of shape {v.shape}; "
                "give one vector (all of the same length) per label")
        if len(set(labels)) != len(labels):
            dup = sorted({l for l in labels if labels.count(l) > 1})
            raise S2LConfigError(f"target scheme '{self.name}': duplicate labels {dup}")
        if not np.isfinite(v).all():
            raise S2LConfigError(f"target scheme '{self.name}': target vectors must be finite")
        _, first = np.unique(v, axis=0, return_index=True)
        if len(first) != len(labels):
            raise S2LConfigError(
                f"target scheme '{self.name}': two labels share one target vector, so nearest-target "
                "decoding could not tell them apart; give every label its own vector")
        v = v.copy()
        v.setflags(write=False)
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "vectors", v)

    @property
    def dim(self) -> int:
        """k, the length of the target vectors."""
        return int(self.vectors.shape[1])

    def resolve(self, label: Any) -> str:
        """Canonical label for ``label``; integers are accepted for bar-style labels (2 -> "+2")."""
        if isinstance(label, str) and label in self.labels:
            return label
        if isinstance(label, (Integral, np.integer)) and not isinstance(label, bool):
            if bar_label(int(label)) in self.labels:
                return bar_label(int(label))
        elif isinstance(label, (Real, np.floating)) and float(label).is_integer():
            if bar_label(int(label)) in self.labels:
                return bar_label(int(label))
        if str(label) in self.labels:
            return str(label)
        raise LabelError(
            f"label {label!r} is not defined by target scheme '{self.name}' (known labels: "
            f"{', '.join(self.labels)}); fix the trial's label or use a scheme that defines it")

    def resolve_all(self, labels: Iterable[Any]) -> list[str]:
        """:meth:`resolve` of each label."""
        return [self.resolve(l) for l in labels]

    def index(self, label: Any) -> int:
        """The position of ``label`` (resolved) in :attr:`labels`."""
        return self.labels.index(self.resolve(label))

    def vector(self, label: Any) -> np.ndarray:
        """The target vector (k,) of ``label``."""
        return self.vectors[self.index(label)]

    def targets_for(self, labels: Iterable[Any]) -> np.ndarray:
        """(N, k) matrix of the target vectors of ``labels``."""
        return np.array([self.vector(l) for l in labels], dtype=np.float64).reshape(-1, self.dim)

    def subset(self, labels: Iterable[Any] | None) -> TargetScheme:
        """The scheme restricted to ``labels`` (in scheme order); ``None`` = the whole scheme."""
        if labels is None:
            return self
        want = set(self.resolve_all(labels))
        if not want:
            raise LabelError("the candidate set is empty; give at least one label to decode to")
        keep = [i for i, l in enumerate(self.labels) if l in want]
        return TargetScheme(self.name, tuple(self.labels[i] for i in keep), self.vectors[keep])

    def decode(self, outputs: Any, candidates: Iterable[Any] | None = None) -> Decoding:
        """Nearest-target decoding of ``outputs`` among ``candidates`` (default: every label)."""
        sub = self.subset(candidates)
        return decode_nearest(outputs, sub.vectors, sub.labels)

    def to_dict(self) -> dict:
        """The scheme as plain data; the inverse of :meth:`from_dict`."""
        return {"name": self.name, "labels": list(self.labels), "vectors": self.vectors.tolist()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TargetScheme:
        """The scheme from :meth:`to_dict`'s output ("name" optional, default "custom")."""
        return cls(str(d.get("name", "custom")), tuple(d["labels"]), np.asarray(d["vectors"], dtype=float))

    def __repr__(self) -> str:
        return f"TargetScheme(name={self.name!r}, labels={list(self.labels)}, dim={self.dim})"


def cross_scheme() -> TargetScheme:
    """Task I: c1=[1,0], c2=[0,1], c3=[-1,0], c4=[0,-1] for coor1..coor4."""
    return TargetScheme("cross", CROSS_LABELS, np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], float))


def bar_scheme(offsets: Iterable[int] = range(-4, 5)) -> TargetScheme:
    """Task II/III: c_o = [o, 0] for integer offsets (default -4..+4)."""
    offs = []
    for o in offsets:
        if isinstance(o, bool) or not float(o).is_integer():
            raise S2LConfigError(f"bar offsets must be integers, got {o!r}")
        offs.append(int(o))
    offs = sorted(set(offs))
    return TargetScheme("bar", tuple(bar_label(o) for o in offs), np.array([[o, 0.0] for o in offs], float))


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    keys = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in keys:
            raise S2LConfigError(f"duplicate key {key!r} in target file (line {key_node.start_mark.line + 1})")
        keys.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _json_no_dups(pairs: list[tuple[str, Any]]) -> dict:
    d: dict = {}
    for k, v in pairs:
        if k in d:
            raise S2LConfigError(f"duplicate key {k!r} in target file")
        d[k] = v
    return d


def scheme_from_spec(spec: Any, default_name: str = "custom") -> TargetScheme:
    """Build a scheme from a parsed target specification (see module docstring)."""
    if not isinstance(spec, Mapping):
        raise S2LConfigError("a target specification must be a mapping with a 'targets' or 'scheme' key")
    if "scheme" in spec:
        kind = str(spec["scheme"]).lower()
        if kind == "cross":
            return cross_scheme()
        if kind == "bar":
            return bar_scheme(spec.get("offsets", range(-4, 5)))
        raise S2LConfigError(f"unknown built-in scheme {spec['scheme']!r}; use 'cross', 'bar' or a 'targets' table")
    if "targets" not in spec:
        raise S2LConfigError("target specification has no 'targets' key (label -> vector table)")
    name = str(spec.get("name", default_name))
    tg = spec["targets"]
    if isinstance(tg, Mapping):
        items = list(tg.items())
    elif isinstance(tg, list):
        try:
            items = [(e["label"], e["vector"]) for e in tg]
        except (TypeError, KeyError):
            raise S2LConfigError("each entry of a 'targets' list needs 'label' and 'vector'") from None
    else:
        raise S2LConfigError("'targets' must be a label -> vector mapping or a list of {label, vector}")
    labels, vecs = [], []
    for lab, vec in items:
        v = np.atleast_1d(np.asarray(vec, dtype=object))
        try:
            v = v.astype(np.float64)
        except (TypeError, ValueError):
            raise S2LConfigError(f"target {lab!r}: vector {vec!r} is not numeric") from None
        if v.ndim != 1:
            raise S2LConfigError(f"target {lab!r}: vector must be a flat list of numbers")
        labels.append(bar_label(lab) if isinstance(lab, int) and not isinstance(lab, bool) else str(lab))
        vecs.append(v)
    if len({v.shape for v in vecs}) > 1:
        raise S2LConfigError(f"target scheme '{name}': all target vectors must have the same length")
    return TargetScheme(name, tuple(labels), np.array(vecs) if vecs else np.zeros((0, 1)))


def load_targets(path: str | Path) -> TargetScheme:
    """Load a custom target scheme from a ``.yaml``/``.yml`` or ``.json`` file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise S2LConfigError(f"cannot read target file {p}: {exc.strerror or exc}") from None
    try:
        if p.suffix.lower() == ".json":
            spec = json.loads(text, object_pairs_hook=_json_no_dups)
        else:
            spec = yaml.load(text, Loader=_UniqueKeyLoader)  # a safe loader subclass
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        kind = "JSON" if p.suffix.lower() == ".json" else "YAML"
        raise S2LConfigError(f"target file {p} is not valid {kind}: {exc}") from None
    return scheme_from_spec(spec, default_name=p.stem)


def as_scheme(obj: Any) -> TargetScheme:
    """Accept a TargetScheme, a label -> vector mapping, a path, or the names 'cross' / 'bar'."""
    if isinstance(obj, TargetScheme):
        return obj
    if isinstance(obj, str) and obj in ("cross", "bar"):
        return cross_scheme() if obj == "cross" else bar_scheme()
    if isinstance(obj, (str, Path)):
        return load_targets(obj)
    if isinstance(obj, Mapping):
        return scheme_from_spec({"targets": dict(obj)})
    raise S2LConfigError(
        f"cannot use {type(obj).__name__} as targets; pass a TargetScheme, a label -> vector dict, "
        "'cross', 'bar' or a target file path")


__all__ = [
    "TargetScheme", "Decoding", "decode_nearest", "cross_scheme", "bar_scheme", "bar_label",
    "load_targets", "scheme_from_spec", "as_scheme", "CROSS_LABELS",
]
