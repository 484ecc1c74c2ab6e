"""JSON helpers of the stability results: inf and nan as null, complex numbers as [re, im]."""

from __future__ import annotations

import math

import numpy as np


def _jsonable(x):
    """Floats (inf/nan → None), complex → [re, im], arrays → lists, recursively."""
    if x is None or isinstance(x, (str, bool)):
        return x
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, (complex, np.complexfloating)):
        return [_jsonable(x.real), _jsonable(x.imag)]
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    raise TypeError(f"cannot serialize {type(x)}")


def _cplx(r) -> list:
    return [[float(z.real), float(z.imag)] for z in np.asarray(r, dtype=complex)]
