"""Read-only arrays for results that threads share."""

from __future__ import annotations

import numpy as np


def readonly(a, dtype=None) -> np.ndarray:
    """A C-contiguous, read-only view of ``a`` (converted to ``dtype`` if given).

    The caller's array is never changed: when ``a`` is already contiguous and of
    the right type, a view of it is made read-only, not ``a`` itself. ``None``
    passes through.

    Examples
    --------
    >>> x = np.zeros(3)
    >>> y = readonly(x)
    >>> y.flags.writeable, x.flags.writeable
    (False, True)
    >>> readonly([1, 2], np.float32).dtype
    dtype('float32')
    """
    if a is None:
        return None
    v = np.ascontiguousarray(a, dtype=dtype).view()
    v.setflags(write=False)
    return v
