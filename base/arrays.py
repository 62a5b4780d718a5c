"""Array contracts: read-only, shape-checked copies, with named axes checked against each other.

A shape is a tuple of axis specs: an ``int`` (that exact size), ``None`` (any size) or a ``str``, an axis name
(``"C"``, ``"F"``, ``"J"``...). A name is bound by the first array that has it and every later array checked
against it, so ``xy (C, F, J, 2)`` and ``score (C, F, J)`` of one object cannot disagree. A mismatch is a
:class:`~base.errors.ShapeError` naming the array, the expected shape (with the bound sizes) and the given one.
"""

from __future__ import annotations

import numpy as np

from base.errors import ShapeError

AxisSpec = int | str | None


def _expected(shape: tuple[AxisSpec, ...], sizes: dict[str, int]) -> str:
    def one(s):
        if s is None:
            return "*"
        if isinstance(s, str):
            return f"{s}={sizes[s]}" if s in sizes else s
        return str(s)

    return "(" + ", ".join(one(s) for s in shape) + ")"


class Axes:
    """Sizes of named axes, bound on first sight and checked on every later array.

    Example::

        axes = Axes(C=len(names))
        xy = axes.frozen(xy, "Tracks2D.xy", ("C", "F", "J", 2))
        score = axes.frozen(score, "Tracks2D.score", ("C", "F", "J"))   # must agree with xy
    """

    def __init__(self, **sizes: int):
        self.sizes: dict[str, int] = {k: int(v) for k, v in sizes.items()}

    def check(self, shape: tuple[int, ...], name: str, expected: tuple[AxisSpec, ...]) -> tuple[int, ...]:
        """Check ``shape`` against ``expected``, binding new axis names; ShapeError on a mismatch."""
        shape = tuple(int(s) for s in shape)
        ok = len(shape) == len(expected)
        bound = dict(self.sizes)
        for want, got in zip(expected, shape) if ok else ():
            if isinstance(want, str):
                if bound.setdefault(want, got) != got:
                    ok = False
            elif want is not None and want != got:
                ok = False
        if not ok:
            raise ShapeError(name, _expected(expected, self.sizes), shape)
        self.sizes = bound
        return shape

    def frozen(self, value, name: str, shape: tuple[AxisSpec, ...], dtype=float) -> np.ndarray:
        """A read-only copy of ``value`` as ``dtype``, checked against ``shape``."""
        arr = np.array(value, dtype=dtype)
        self.check(arr.shape, name, shape)
        arr.setflags(write=False)
        return arr


def frozen_array(value, name: str, shape: tuple[AxisSpec, ...], dtype=float) -> np.ndarray:
    """A read-only copy of ``value`` as ``dtype``, checking its shape (``None`` matches any size; a name any
    size, the same wherever it appears)."""
    return Axes().frozen(value, name, shape, dtype)


def evenly_spaced(count: int, wanted: int) -> np.ndarray:
    """``(K,)`` evenly spaced positions among ``count`` (frames), first and last included, ``K <= wanted``; all of
    them when ``wanted >= count``."""
    if count == 0:
        return np.zeros(0, dtype=int)
    return np.unique(np.round(np.linspace(0, count - 1, min(wanted, count))).astype(int))
