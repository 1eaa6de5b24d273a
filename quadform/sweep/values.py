"""Values of sweeps as ``--set`` text and as strict JSON."""
from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import yaml


def format_value(v: Any) -> str:
    """A value as ``--set`` text that parses back (YAML) to exactly the same value."""
    if type(v) is float:  # the draws' values: floats and lists of them, first
        return _yaml_float(v)
    if type(v) is list and all(type(x) is float for x in v):
        return "[" + ", ".join(map(_yaml_float, v)) + "]"
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return _yaml_float(float(v))
    if v is None:
        return "null"
    if isinstance(v, str):
        try:
            same = yaml.safe_load(v) == v
        except yaml.YAMLError:
            same = False
        return v if same and "," not in v and "=" not in v else json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{format_value(str(k))}: {format_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot format {v!r} as an override value")


def _yaml_float(x: float) -> str:
    r = repr(x)
    if "e" not in r and "n" not in r:  # digits and a dot ("nan", "inf" and exponents below)
        return r
    if math.isnan(x):
        return ".nan"
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    if "e" in r and "." not in r.split("e")[0]:  # PyYAML (YAML 1.1) wants a dot: 1.0e-05
        mant, exp = r.split("e")
        r = f"{mant}.0e{exp}"
    return r


def _tolist(a: Any) -> Any:
    a = np.asarray(a, dtype=float)
    return float(a) if a.ndim == 0 else [float(x) for x in a.reshape(-1)]


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _strict(v: Any) -> Any:
    """JSON-able, with non-finite floats as None."""
    if isinstance(v, dict):
        return {str(k): _strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_strict(x) for x in v]
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, str) or v is None:
        return v
    return repr(v)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())

