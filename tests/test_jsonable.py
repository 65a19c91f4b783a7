"""The one JSON encoder default (grav_design.jsonable): numpy values and paths, nothing else."""

import json
from pathlib import Path

import numpy as np
import pytest

from grav_design.jsonable import json_default, json_default_or_str


def test_numpy_values_and_paths_become_json():
    data = {"a": np.float32(1.5), "b": np.arange(3, dtype=np.int64), "c": np.bool_(True), "p": Path("/x/y.ply")}
    assert json.loads(json.dumps(data, default=json_default)) == {"a": 1.5, "b": [0, 1, 2], "c": True, "p": "/x/y.ply"}


def test_anything_else_is_refused_or_shown_as_text():
    with pytest.raises(TypeError, match="object is not JSON serialisable"):
        json.dumps({"x": object()}, default=json_default)
    assert json.loads(json.dumps({"x": {1, 2}}, default=json_default_or_str)) == {"x": "{1, 2}"}
