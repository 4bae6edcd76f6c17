"""drivebench: evaluation service and leaderboard for the Segway DRIVE benchmark."""

__version__ = "0.1.0"
