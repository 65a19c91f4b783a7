"""The one ``json.dumps(default=...)`` of the package: numpy values and paths as JSON.

A leaf module (imports nothing from grav_design, not even numpy) so that the light CLI paths
(``grav-design info``) can use it too.
"""

from __future__ import annotations

import os
from typing import Any


def json_default(obj: Any) -> Any:
    """numpy arrays and scalars as lists and numbers, paths as strings; anything else is a
    ``TypeError`` (``json.dumps``'s own contract), so a wrong value is never written silently."""
    if hasattr(obj, "tolist"):  # numpy.ndarray and numpy scalars (np.generic.tolist() is .item())
        return obj.tolist()
    if hasattr(obj, "__fspath__"):
        return os.fspath(obj)
    raise TypeError(f"value of type {type(obj).__name__} is not JSON serialisable")


def json_default_or_str(obj: Any) -> Any:
    """As :func:`json_default`, but anything else becomes its ``str`` (reports and exports that
    show a value to a person rather than store it)."""
    try:
        return json_default(obj)
    except TypeError:
        return str(obj)
