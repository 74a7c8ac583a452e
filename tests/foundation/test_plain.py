"""s2l_common.plain: numpy results as plain YAML data and strict JSON."""
from __future__ import annotations

import json

import numpy as np
import yaml

from s2l_common.plain import jsonable, plain


def test_plain_gives_python_values_yaml_writes_plainly():
    x = {"a": np.float64(1.5), "b": (np.int64(2), np.bool_(True)), "c": np.arange(3), "d": "text",
         "e": float("nan")}
    out = plain(x)
    assert out["b"] == [2, True] and out["c"] == [0, 1, 2] and out["d"] == "text"
    assert type(out["a"]) is float and type(out["b"][0]) is int and type(out["b"][1]) is bool
    assert np.isnan(out["e"])                                   # YAML has .nan; kept
    assert "!!python" not in yaml.safe_dump(out)


def test_jsonable_is_strict_json():
    x = {1: np.float32(0.25), "nan": [np.nan, float("inf")], "arr": np.array([[1, 2]]), "ok": np.bool_(False)}
    out = jsonable(x)
    assert out == {"1": 0.25, "nan": [None, None], "arr": [[1, 2]], "ok": False}
    json.dumps(out, allow_nan=False)
