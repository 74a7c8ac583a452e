"""Label override files: labels, containers and payload masses keyed by trial id (CSV or YAML).

An override file replaces what a trial's events say; fields given win, others stay.
"""
from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from s2l_common.labels import label_value

from .errors import LabelFileError


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: the problem and where (PyYAML's message spans several lines)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or " ".join(str(exc).split())
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else problem


def read_label_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a label override file: ``{trial_id: {"label": ..., ["container"], ["payload_mass_g"]}}``.

    CSV (``.csv``): a header row with ``trial_id`` and ``label`` and optionally ``container``
    and ``payload_mass_g``. YAML/JSON (``.yaml``, ``.yml``, ``.json``): either a mapping
    ``trial_id: label`` / ``trial_id: {label: ..., container: ..., payload_mass_g: ...}``, or
    a list of such mappings with a ``trial_id`` key (optionally under a top-level ``trials:``).
    Keys may be bare trial ids or ``<bag folder name>:<trial_id>``.

    Args:
        path: the file (.csv, .yaml, .yml or .json).

    Returns:
        trial id -> the fields the file gives for it (bar labels as ``label_value`` parses them).

    Raises:
        LabelFileError: missing file, unknown type, bad columns or fields, an id listed twice, a
            mass that is not a number.
    """
    p = Path(path)
    if not p.is_file():
        raise LabelFileError(f"label file {p} does not exist; give the path of a CSV or YAML file")
    allowed = {"label", "container", "payload_mass_g"}
    out: dict[str, dict[str, Any]] = {}

    def add(tid: Any, row: Mapping[str, Any], where: str) -> None:
        tid = str(tid).strip()
        if not tid:
            raise LabelFileError(f"{p}{where}: empty trial_id")
        if tid in out:
            raise LabelFileError(f"{p}{where}: trial_id {tid!r} appears twice; keep one entry per trial")
        unknown = sorted(set(row) - allowed)
        if unknown:
            raise LabelFileError(f"{p}{where}: unknown field(s) {unknown}; allowed: trial_id, "
                                 f"{', '.join(sorted(allowed))}")
        entry: dict[str, Any] = {}
        label = row.get("label")
        if label is not None and (not isinstance(label, (str, int)) or isinstance(label, bool)):
            raise LabelFileError(f"{p}{where}: label {label!r} is not a label; give text (coor1, +3) "
                                 "or an integer bar offset")
        if label not in (None, "") and label_value(label) != "":
            entry["label"] = label_value(label)
        if row.get("container") not in (None, ""):
            entry["container"] = str(row["container"]).strip()
        if row.get("payload_mass_g") not in (None, ""):
            try:
                mass = float(row["payload_mass_g"])
            except (TypeError, ValueError, OverflowError):
                mass = math.nan
            if not (math.isfinite(mass) and mass >= 0):
                raise LabelFileError(f"{p}{where}: payload_mass_g {row['payload_mass_g']!r} is not "
                                     "a mass (a number of grams >= 0)")
            entry["payload_mass_g"] = mass
        if not entry:
            raise LabelFileError(f"{p}{where}: trial {tid!r} has neither label, container nor mass")
        out[tid] = entry

    if p.suffix.lower() == ".csv":
        try:
            with p.open(newline="", encoding="utf-8") as f:
                reader = csv.DictReader(f)
                cols = [c.strip() for c in (reader.fieldnames or [])]
                if "trial_id" not in cols or "label" not in cols:
                    raise LabelFileError(f"{p}: a label CSV needs a header row with columns trial_id,label "
                                         f"(optional: container,payload_mass_g); got {cols}")
                for n, row in enumerate(reader, start=2):
                    row = {k.strip(): (v.strip() if isinstance(v, str) else v) for k, v in row.items() if k}
                    add(row.pop("trial_id"), row, f" line {n}")
        except UnicodeDecodeError as exc:
            raise LabelFileError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start}); save it as "
                                 "UTF-8 CSV") from None
        except csv.Error as exc:
            raise LabelFileError(f"{p}: not a valid CSV file ({exc})") from None
        return out
    if p.suffix.lower() not in (".yaml", ".yml", ".json"):
        raise LabelFileError(f"{p}: unknown label file type {p.suffix!r}; use .csv, .yaml, .yml or .json")
    try:
        doc = yaml.safe_load(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise LabelFileError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start}); save it as "
                             "UTF-8") from None
    except yaml.YAMLError as exc:
        raise LabelFileError(f"{p}: not valid YAML/JSON ({_yaml_problem(exc)})") from None
    if isinstance(doc, dict) and set(doc) == {"trials"}:
        doc = doc["trials"]
    if isinstance(doc, dict):
        for tid, v in doc.items():
            add(tid, v if isinstance(v, dict) else {"label": v}, f" entry {tid!r}")
    elif isinstance(doc, list):
        for n, v in enumerate(doc):
            if not isinstance(v, dict) or "trial_id" not in v:
                raise LabelFileError(f"{p} item {n}: expected a mapping with trial_id and label")
            v = dict(v)
            add(v.pop("trial_id"), v, f" item {n}")
    else:
        raise LabelFileError(f"{p}: expected a mapping trial_id -> label or a list of "
                             "{trial_id, label} entries")
    return out


__all__ = ["read_label_file"]
