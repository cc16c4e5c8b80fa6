"""Input checking shared by every public constructor (private module)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import (
    DimensionError,
    InvalidParameterError,
    NonFiniteError,
    UnknownOptionError,
)

__all__ = [
    "FloatArray",
    "as_array",
    "as_matrix",
    "as_vector",
    "check_callable",
    "check_finite",
    "check_options",
    "flag",
    "positive_float",
    "positive_int",
]

FloatArray = NDArray[np.float64]


def check_finite(array: FloatArray, name: str) -> FloatArray:
    """Raise :class:`NonFiniteError` if ``array`` holds NaN or infinity."""
    if not np.all(np.isfinite(array)):
        bad = int(np.size(array) - np.count_nonzero(np.isfinite(array)))
        raise NonFiniteError(
            f"{name} contains {bad} non-finite value(s) (NaN or inf); "
            f"pass finite numbers (check the sensor or simulator that produced {name})"
        )
    return array


def as_array(value: ArrayLike, name: str, *, finite: bool = True) -> FloatArray:
    """Convert ``value`` to a float64 array, checking it is numeric (and finite)."""
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"{name} must be a numeric array, got {value!r}") from exc
    if finite:
        check_finite(array, name)
    return array


def as_vector(
    value: ArrayLike, name: str, size: int | None = None, *, finite: bool = True
) -> FloatArray:
    """Convert ``value`` to a 1-D float array of the given ``size``."""
    array = as_array(value, name, finite=finite)
    if array.ndim == 0 and size is not None:
        array = np.full(size, float(array))
    if array.ndim != 1:
        raise DimensionError(f"{name} must be a 1-D vector, got an array of shape {array.shape}")
    if size is not None and array.shape[0] != size:
        raise DimensionError(f"{name} must have length {size}, got length {array.shape[0]}")
    return array


def as_matrix(
    value: ArrayLike,
    name: str,
    shape: tuple[int | None, int | None] = (None, None),
    *,
    finite: bool = True,
) -> FloatArray:
    """Convert ``value`` to a 2-D float array, checking the dimensions given."""
    array = as_array(value, name, finite=finite)
    if array.ndim != 2:
        raise DimensionError(f"{name} must be a 2-D array, got shape {array.shape}")
    for axis, expected in enumerate(shape):
        if expected is not None and array.shape[axis] != expected:
            want = tuple("*" if s is None else s for s in shape)
            raise DimensionError(f"{name} must have shape {want}, got {array.shape}")
    return array


def positive_float(value: Any, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float, raising unless it is finite and positive."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{name} must be a number, got {value!r}") from exc
    if not np.isfinite(number):
        raise NonFiniteError(f"{name} must be finite, got {number}")
    if number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InvalidParameterError(f"{name} must be {bound}, got {number}")
    return number


def positive_int(value: Any, name: str, *, minimum: int = 1) -> int:
    """Return ``value`` as an int, raising unless it is an integer ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidParameterError(f"{name} must be an integer, got {value!r}")
    if int(value) < minimum:
        raise InvalidParameterError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def flag(value: Any, name: str) -> bool:
    """Return ``value`` if it is ``True`` or ``False`` (numpy's too), raising otherwise (a
    string such as ``"false"`` would be truthy)."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidParameterError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_options(options: Mapping[str, Any] | None, allowed: Iterable[str], owner: str) -> None:
    """Raise :class:`UnknownOptionError` for keys of ``options`` not in ``allowed``."""
    if not options:
        return
    valid = sorted(allowed)
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise UnknownOptionError(
            f"{owner} got unknown option(s) {unknown}; valid options are {valid}"
        )


def check_callable(value: object, name: str, signature: str) -> Callable[..., Any]:
    """``value`` if it is callable, else :class:`InvalidParameterError` naming ``name`` and the
    expected ``signature``."""
    if not callable(value):
        raise InvalidParameterError(f"{name} must be a function {signature}, got "
                                    f"{type(value).__name__}")
    return value
