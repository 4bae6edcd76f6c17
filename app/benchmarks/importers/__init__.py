"""Importers of real Segway DRIVE downloads, one module per source: pose files (`poses`), ROS1 bags
(`bags`), calibration files (`calibration`); `drive` finds each session's files and writes the
benchmark folder (`drivebench dataset import-drive`)."""

from app.benchmarks.importers.drive import ImportReport, import_drive, location_of, stamp_of
from app.benchmarks.importers.poses import detect_quaternion_order, detect_time_unit, read_pose_file

__all__ = [
    "ImportReport",
    "detect_quaternion_order",
    "detect_time_unit",
    "import_drive",
    "location_of",
    "read_pose_file",
    "stamp_of",
]
