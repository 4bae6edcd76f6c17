"""Trajectory file formats: read and validate at the boundary, write exactly (DESIGN.md §4.1).

Formats (one pose per line; blank lines and `#` comments ignored):

- `tum`   `t x y z qx qy qz qw`, t in decimal seconds, any whitespace.
- `kitti` 12 numbers, the row-major 3x4 `[R | t]` of `T_WC`; row i is image i of the session, so
          the timestamps come from a times file or the session's image timestamps (`times_ns`).
- `euroc` CSV `timestamp_ns, px, py, pz, qw, qx, qy, qz[, ...]` (extra columns, as in EuRoC's
          ground truth with velocities and biases, are ignored); a first header line is allowed.
- `drive` `t_us x y z qw qx qy qz`, t in decimal microseconds (DRIVE's internal files).

Timestamps become int64 nanoseconds straight from the decimal text (split at the point, never through
a float). Every problem raises `InvalidTrajectoryFile` naming the file, the 1-based line and what is
wrong.

Two readers, held against each other by the tests:

- `reference` (`parse_reference`): line by line; it defines what each format accepts and names the
  line of every problem.
- `fast` (`parse_fast`): one pass of numpy's C reader (`np.loadtxt`, a structured dtype: the time
  column as bytes, the others as floats), the time bytes converted to integers digit column by
  digit column. It returns a trajectory only when the file is well formed (ASCII, every row
  valid), and then exactly the reference reader's; anything else it leaves to the reference
  reader.

`parse_trajectory` / `read_trajectory` run the fast reader and fall back to the reference reader;
`writers` writes every format exactly (`format_trajectory`, `format_timestamps`).
"""

from __future__ import annotations

from app.scoring.formats.layout import (
    MAX_MEDIAN_STEP_S,
    MAX_SECONDS,
    QUAT_NORM_TOLERANCE,
    ROTATION_ORTHONORMAL_TOLERANCE,
    DuplicateStamps,
    TrajectoryFormat,
    as_format,
)
from app.scoring.formats.readers import parse_timestamps, parse_trajectory, read_timestamps, read_trajectory
from app.scoring.formats.writers import format_timestamps, format_trajectory, write_trajectory

__all__ = [
    "MAX_MEDIAN_STEP_S",
    "MAX_SECONDS",
    "QUAT_NORM_TOLERANCE",
    "ROTATION_ORTHONORMAL_TOLERANCE",
    "DuplicateStamps",
    "TrajectoryFormat",
    "as_format",
    "format_timestamps",
    "format_trajectory",
    "parse_timestamps",
    "parse_trajectory",
    "read_timestamps",
    "read_trajectory",
    "write_trajectory",
]
