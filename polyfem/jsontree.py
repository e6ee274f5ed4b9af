"""Plain trees for JSON: nested dicts and lists of strings, numbers, booleans and None.

One converter for the results store, the run summaries and ``polyfem summary --json``.
"""
from __future__ import annotations

import math

import numpy as np

from .estimate import Estimate

__all__ = ["plain"]


def plain(obj, *, arrays: bool = False, strict: bool = False):
    """``obj`` with tuples as lists and numpy scalars as Python numbers.

    Parameters
    ----------
    obj
        Nested dicts, lists, tuples, numpy arrays and scalars, numbers, strings.
    arrays : bool
        Numpy arrays become (nested) lists; otherwise they are kept.
    strict : bool
        Strict JSON: arrays become lists, non-finite floats None and an
        :class:`~polyfem.estimate.Estimate` ``{"value": ..., "se": ...}``.

    >>> plain({"a": (1, np.int64(2)), "b": np.array([0.5, np.nan])}, strict=True)
    {'a': [1, 2], 'b': [0.5, None]}
    """
    arrays = arrays or strict
    if isinstance(obj, dict):
        return {k: plain(v, arrays=arrays, strict=strict) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v, arrays=arrays, strict=strict) for v in obj]
    if isinstance(obj, np.ndarray) and arrays:
        return plain(obj.tolist(), arrays=arrays, strict=strict)
    if isinstance(obj, np.generic):
        return plain(obj.item(), arrays=arrays, strict=strict)
    if strict and isinstance(obj, Estimate):
        return {"value": plain(obj.value, strict=True), "se": plain(obj.standard_error, strict=True)}
    if strict and isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
