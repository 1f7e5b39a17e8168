"""Input checks shared by the wrappers (errors name the parameter)."""

from __future__ import annotations

import numbers
import os
from typing import Any, Optional

import numpy as np


def array(x: Any, name: str, ndim: Optional[int] = None) -> np.ndarray:
    """``x`` as a C-contiguous float64 array (of ``ndim`` dimensions)."""
    try:
        a = np.ascontiguousarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected an array of numbers ({e})") from None
    if ndim is not None and a.ndim != ndim:
        raise ValueError(
            f"{name}: expected a {ndim}-D array, got shape {tuple(a.shape)}"
        )
    return a


def count(x: Any, name: str, minimum: int = 0) -> int:
    """``x`` as an integer of at least ``minimum``."""
    if isinstance(x, bool) or not isinstance(x, numbers.Integral):
        raise TypeError(f"{name}: expected an integer, got {type(x).__name__}")
    v = int(x)
    if v < minimum:
        raise ValueError(f"{name}: must be at least {minimum}, got {v}")
    return v


def number(x: Any, name: str) -> float:
    """``x`` as a float."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"{name}: expected a number, got {type(x).__name__}")
    return float(x)


def path(x: Any, name: str) -> str:
    """``x`` (str or os.PathLike) as a path string."""
    try:
        return os.fspath(x)
    except TypeError:
        raise TypeError(
            f"{name}: expected a path (str or os.PathLike), got {type(x).__name__}"
        ) from None


def jsonable(x: Any) -> Any:
    """Numpy arrays and scalars inside dicts and lists as plain Python values."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return x
