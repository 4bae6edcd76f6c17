"""Array type aliases of the scorer, declared once (STYLE.md convention 4).

mypy sees only the dtype; the shape and unit of each array are written down where it is declared
(docstrings, field comments), using the names below:

- `FloatArray` float64, e.g. positions (N, 3) m, poses (N, 4, 4), rotations (N, 3, 3),
  quaternions (N, 4) as qx qy qz qw, errors (N,)
- `IntArray` int64, e.g. timestamps `t_ns` (N,) in integer nanoseconds
- `BoolArray` bool masks, (N,)
- `IndexArray` intp indices into another array, (M,)

The shape-named aliases say the shape in the signature itself; they are the same types.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
IndexArray = NDArray[np.intp]

TimesNs = IntArray
"""(N,) int64 timestamps in nanoseconds."""
Positions = FloatArray
"""(N, 3) positions in metres."""
Quaternions = FloatArray
"""(N, 4) unit quaternions, qx qy qz qw."""
Rotations = FloatArray
"""(N, 3, 3) rotation matrices."""
Poses = FloatArray
"""(N, 4, 4) homogeneous SE(3) transforms."""
