"""Validation of inputs: joints, active sets, limits, counts and numbers.

The one bottom module that checks what a caller passed in; each check raises
:class:`~lkm_pin.errors.InputError` (or its subclass
:class:`~lkm_pin.errors.ActiveSetError`) naming the value and what is valid.
Joints are given against a knot's joint labels in loop order (``knot.labels``),
so that this module needs nothing above :mod:`lkm_pin.errors`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import TypeGuard

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ActiveSetError, InputError

#: Degrees of freedom removed by closing one spatial loop.
LOOP_CONSTRAINTS = 6

JointSpec = str | int
LimitSpec = tuple[float, float] | Mapping[str, tuple[float, float]] | ArrayLike | None


#: A decimal number as files write them: digits, an optional fraction and exponent
#: (no Python-only spellings such as ``1_0``, no ``inf`` or ``nan``, no white space).
DECIMAL = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_DECIMAL = re.compile(DECIMAL)


def is_decimal(text: str) -> bool:
    """Whether text is one :data:`DECIMAL` number."""
    return _DECIMAL.fullmatch(text) is not None


def as_real_array(value: object) -> NDArray[np.float64]:
    """Value as a float array, or an empty array if it is not an array of real numbers.

    Strings, booleans, complex numbers and ragged sequences come back empty,
    so that the caller's shape check rejects them with its own message.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        return np.full(0, np.nan)
    if raw.dtype.kind not in "iuf":
        return np.full(0, np.nan)
    return np.asarray(raw, dtype=float)


def format_joint_set(labels: Sequence[str], indices: Iterable[int]) -> str:
    """Labels of a joint set as one string ("ABCJKL"; space-separated for long labels)."""
    chosen = [labels[i] for i in sorted(indices)]
    return "".join(chosen) if all(len(x) == 1 for x in labels) else " ".join(chosen)


def parse_joint(labels: Sequence[str], joint: JointSpec, name: str) -> int:
    """Loop index of a joint given by label or index, among the joints labelled labels."""
    n = len(labels)
    if isinstance(joint, (int, np.integer)) and not isinstance(joint, bool):
        if 0 <= int(joint) < n:
            return int(joint)
    elif isinstance(joint, str) and joint in labels:
        return labels.index(joint)
    raise InputError(name, joint, f"a joint label in {''.join(labels)} or an index 0..{n - 1}")


def parse_active(labels: Sequence[str], active: str | Sequence[JointSpec]) -> tuple[int, ...]:
    """Loop indices (ascending) of an active set given as labels or indices.

    Raises:
        ActiveSetError: Unknown or repeated joints, or not exactly n - 6 of them.
    """
    n = len(labels)
    expected = f"{n - LOOP_CONSTRAINTS} distinct joints out of {''.join(labels)}"
    if isinstance(active, str):
        text = active.replace(",", " ")
        items: list[JointSpec] = list(text.split()) if " " in text.strip() else list(text.strip())
        if not all(len(x) == 1 for x in labels) and " " not in text.strip():
            items = [text.strip()]
    else:
        try:
            items = list(active)
        except TypeError:
            raise ActiveSetError("active", active, expected) from None
    indices = []
    for item in items:
        try:
            indices.append(parse_joint(labels, item, "active"))
        except InputError:
            raise ActiveSetError("active", active, f"{expected} (unknown joint {item!r})") from None
    if len(set(indices)) != len(indices) or len(indices) != n - LOOP_CONSTRAINTS:
        raise ActiveSetError("active", active, expected)
    return tuple(sorted(indices))


def parse_limits(labels: Sequence[str], limits: LimitSpec) -> NDArray[np.float64]:
    """(n, 2) joint limits in loop order from the accepted forms (see KnotManipulator)."""
    n = len(labels)
    table = np.tile([-math.inf, math.inf], (n, 1))
    if limits is None:
        return table
    if isinstance(limits, Mapping):
        for label, bounds in limits.items():
            table[parse_joint(labels, label, "joint_limits")] = check_bounds(
                bounds, f"joint_limits[{label!r}]"
            )
        return table
    arr = as_real_array(limits)
    if arr.shape == (2,):
        table[:] = check_bounds(arr, "joint_limits")
        return table
    if arr.shape == (n, 2):
        for i in range(n):
            table[i] = check_bounds(arr[i], f"joint_limits[{i}] (joint {labels[i]})")
        return table
    raise InputError(
        "joint_limits",
        limits,
        f"None, a (lower, upper) pair, a mapping label -> "
        f"(lower, upper) or an ({n}, 2) array [rad]",
    )


def check_bounds(bounds: ArrayLike, name: str) -> NDArray[np.float64]:
    """One joint's (lower, upper) limits [rad] as an array, home q = 0 inside or unlimited."""
    arr = as_real_array(bounds)
    unlimited = arr.shape == (2,) and arr[0] == -math.inf and arr[1] == math.inf
    if arr.shape != (2,) or not (
        unlimited or (np.all(np.isfinite(arr)) and arr[0] <= 0.0 <= arr[1] and arr[0] < arr[1])
    ):
        raise InputError(
            name,
            bounds,
            "(lower, upper) [rad], finite with lower <= 0 <= upper and "
            "lower < upper (home q = 0 must be inside), or (-inf, inf) for unlimited",
        )
    return arr


def check_link_index(link: int, n: int, name: str) -> int:
    """A link index 0..n - 1 as an int."""
    if isinstance(link, (int, np.integer)) and not isinstance(link, bool) and 0 <= int(link) < n:
        return int(link)
    raise InputError(name, link, f"a link index 0..{n - 1}")


def check_positive(name: str, value: float) -> None:
    """Raise unless value is a positive finite real number (not a bool)."""
    if isinstance(value, bool) or not (
        isinstance(value, (int, float, np.floating, np.integer))
        and math.isfinite(value)
        and value > 0
    ):
        raise InputError(name, value, "a positive finite number")


def check_count(name: str, value: object, minimum: int = 0, what: str = "") -> int:
    """A whole number >= minimum (a Python or NumPy integer, not a bool) as an int.

    Args:
        name: Name of the option, for the error.
        value: The value given.
        minimum: Smallest valid value.
        what: What is valid, in words, for the error (default "a whole number >= minimum").
    """
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, (int, np.integer))
        or value < minimum
    ):
        raise InputError(name, value, what or f"a whole number >= {minimum}")
    return int(value)


def check_flag(name: str, value: object) -> bool:
    """A yes/no option (a Python or NumPy bool) as a bool."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(name, value, "True or False")
    return bool(value)


def check_callback(name: str, value: object) -> None:
    """None or something callable."""
    if value is not None and not callable(value):
        raise InputError(name, value, "None or a callable")


def nearest_joints(n: int, fixed_link: int) -> tuple[int, ...]:
    """The n - 6 joints nearest the fixed link, alternating sides (ABCJKL for the trefoil)."""
    count = n - LOOP_CONSTRAINTS
    forward = [(fixed_link + t) % n for t in range((count + 1) // 2)]
    backward = [(fixed_link - 1 - t) % n for t in range(count // 2)]
    return tuple(sorted(forward + backward))


def is_float_vector(value: object, size: int) -> TypeGuard[NDArray[np.float64]]:
    """Whether value is already a float64 array of this shape (the engine checks the rest)."""
    return type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,)


def check_configuration(q: object, labels: Sequence[str], name: str = "q") -> NDArray[np.float64]:
    """A loop-order configuration (None means home) as a finite float array of n angles."""
    n = len(labels)
    if q is None:
        return np.zeros(n)
    if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (n,) and np.isfinite(q).all():
        return q
    arr = as_real_array(q)
    if arr.shape != (n,) or not np.isfinite(arr).all():
        raise InputError(name, q, f"{n} finite joint angles in loop order {''.join(labels)} [rad]")
    return arr


def check_configurations(q: object, labels: Sequence[str], name: str = "q") -> NDArray[np.float64]:
    """(k, n) loop-order configurations as a finite float array (a batch)."""
    n = len(labels)
    arr = as_real_array(q)
    if arr.ndim != 2 or arr.shape[1] != n or not np.isfinite(arr).all():
        raise InputError(
            name,
            getattr(arr, "shape", q),
            f"a (k, {n}) array of finite joint angles in loop order {''.join(labels)} [rad]",
        )
    return np.ascontiguousarray(arr)


def check_active_values(
    values: object, active: str, count: int, name: str, what: str, unit: str, batch: bool = False
) -> NDArray[np.float64]:
    """One finite number per active joint (or, with batch, a (k, count) array of them).

    Args:
        values: The values given.
        active: The active set's labels ("ABCJKL"), for the error.
        count: Number of active joints.
        name: Name of the argument.
        what: What the values are ("angles", "rates").
        unit: Their unit ("rad", "rad/s").
        batch: Accept (k, count) arrays.
    """
    if (
        type(values) is np.ndarray
        and values.dtype == np.float64
        and values.shape == (count,)
        and np.isfinite(values).all()
    ):
        return values
    array = as_real_array(values)
    if batch and array.ndim == 2 and array.shape[1] == count and np.isfinite(array).all():
        return np.ascontiguousarray(array)
    if array.shape != (count,) or not np.isfinite(array).all():
        shape = f" or a (k, {count}) array of them" if batch else ""
        raise InputError(
            name,
            values,
            f"{count} finite {what} for the active joints {active} in loop order [{unit}]{shape}",
        )
    return array
