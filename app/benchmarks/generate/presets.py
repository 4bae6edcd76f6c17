"""What a generated benchmark contains: locations, their floor plans and the session plan.

`plan_benchmark(preset, seed)` is cheap (no trajectories) so tests can check a preset's shape.

- `paper`: the paper's Table I — 8 locations, 74 sessions (64 with a lidar reference), dates within
  each location's earliest…latest day. Where the paper names sessions (Table III: the 17 lidar
  sessions of B2_F1 and 26 of B6_B1 with their travelled distance L and duration t_n; Table II: the
  two joycity sessions of 2018-09-12) the plan uses those names, lengths and durations and the
  paper's mapping sessions (B2_F1/2018-09-28_15-54-50, B6_B1/2018-08-02_18-42-03). Which joycity
  floor each Table II session belongs to is not stated; the plan puts 14-43-45 on F7 and 15-38-08
  on F8. Other sessions draw a length from a log-normal (median 350 m, 40 m … 3.7 km; one lvdi_B1
  session is 40 m, the shortest of the paper's range) and an average speed of 0.5–0.9 m/s
  (Table III's L / t_n).
- `demo`: 3 locations, each with a mapping session, a train session and three test sessions of a few
  hundred metres (B2_F1 includes a test at dusk, when its glass-roofed floor loses localizations).

Splits: the mapping session (the longest lidar session unless the paper names one) is `train`, so
participants can build a gravity-aligned map frame G from its public ground truth. A location needs
two lidar sessions for that: G is the mapping session's W_L (so it must have ground truth) and a
place-recognition pair needs a test session with ground truth. joycity_F8 has one lidar session
(Table I: 2 sessions, 1 with lidar), so it has no mapping session: its lidar session stays a scored
test session of the odometry and mapping tracks (the paper evaluates SLAM on it, Table II) rather
than becoming a mapping session no track could use, and the place-recognition track skips the
location. (DESIGN §3.2's "each location has one mapping session" holds for every location with at
least two lidar sessions.) Of the other
lidar sessions a quarter (rounded down) are `train`, the rest `test`; sessions without lidar are
`train` without ground truth. The earliest test session of each location may show its ground truth
in plots.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from datetime import datetime, timedelta

import numpy as np

from app.benchmarks.generate.floorplan import FloorPlanShape
from app.benchmarks.naming import STAMP_FORMAT, session_name
from app.benchmarks.spec import Role, Split

PRESETS = ("demo", "paper")


@dataclass(frozen=True)
class LocationPreset:
    """A location and how its floor looks: `daylight` ∈ [0, 1] is how much place recognition there
    depends on daylight (glass doors and roofs: high; basements with lights on all day: low)."""

    name: str
    description: str
    shape: FloorPlanShape
    daylight: float


@dataclass(frozen=True)
class SessionPlan:
    name: str
    location: str
    start_time: datetime
    split: Split
    role: Role
    groundtruth: bool
    groundtruth_in_plots: bool
    length_m: float  # target travelled distance
    duration_s: float  # target duration


@dataclass(frozen=True)
class BenchmarkPlan:
    preset: str
    seed: int
    name: str
    description: str
    locations: tuple[LocationPreset, ...]
    sessions: tuple[SessionPlan, ...]


_LOCATIONS: dict[str, LocationPreset] = {
    loc.name: loc
    for loc in (
        LocationPreset(
            "B2_F1",
            "Ground floor of office building B2 (glass doors and roof)",
            FloorPlanShape(4, 3, (14.0, 10.0), hall=True),
            0.9,
        ),
        LocationPreset(
            "B6_B1",
            "First basement of building B6 (lights on all day)",
            FloorPlanShape(6, 4, (16.0, 12.0)),
            0.1,
        ),
        LocationPreset(
            "B6_F1", "Ground floor of building B6", FloorPlanShape(4, 3, (15.0, 11.0), hall=True), 0.7
        ),
        LocationPreset("B6_F5", "Fifth floor offices of building B6", FloorPlanShape(4, 2, (16.0, 9.0)), 0.4),
        LocationPreset(
            "joycity_F7",
            "Joy City shopping mall, 7th floor",
            FloorPlanShape(5, 4, (25.0, 20.0), hall=True),
            0.2,
        ),
        LocationPreset(
            "joycity_F8",
            "Joy City shopping mall, 8th floor",
            FloorPlanShape(5, 4, (25.0, 20.0), hall=True),
            0.2,
        ),
        LocationPreset(
            "lvdi_B1", "Greenland (lvdi) building, first basement", FloorPlanShape(4, 3, (14.0, 12.0)), 0.1
        ),
        LocationPreset(
            "lvdi_F1", "Greenland (lvdi) building, ground floor", FloorPlanShape(3, 3, (14.0, 10.0)), 0.6
        ),
    )
}

# Table I: sessions, sessions with 2-D lidar, earliest and latest day.
TABLE_I: dict[str, tuple[int, int, str, str]] = {
    "B2_F1": (18, 17, "2018-09-21", "2018-12-27"),
    "B6_B1": (29, 26, "2018-08-02", "2018-12-21"),
    "B6_F1": (5, 5, "2018-11-13", "2018-12-10"),
    "B6_F5": (7, 7, "2018-08-21", "2018-12-14"),
    "joycity_F7": (2, 2, "2018-09-12", "2018-09-12"),
    "joycity_F8": (2, 1, "2018-09-12", "2018-09-12"),
    "lvdi_B1": (7, 4, "2018-09-06", "2018-10-11"),
    "lvdi_F1": (4, 2, "2018-09-13", "2018-10-11"),
}

# Sessions the paper names: (stamp, L [m], t_n [s]) from Table III (B2_F1, B6_B1) and Table II.
KNOWN_SESSIONS: dict[str, tuple[tuple[str, float, float], ...]] = {
    "B2_F1": (
        ("2018-09-21_14-46-46", 500.90, 1077.07),
        ("2018-09-28_15-54-50", 419.53, 712.67),
        ("2018-10-12_07-05-30", 393.67, 591.55),
        ("2018-11-01_15-36-43", 393.94, 598.08),
        ("2018-11-15_15-06-32", 403.02, 693.22),
        ("2018-11-19_15-12-44", 334.55, 377.55),
        ("2018-11-19_15-35-14", 242.24, 254.71),
        ("2018-11-19_15-40-58", 340.45, 382.51),
        ("2018-11-20_14-58-12", 488.74, 510.01),
        ("2018-11-22_14-15-54", 817.01, 700.09),
        ("2018-11-22_14-30-03", 147.78, 131.86),
        ("2018-11-22_17-29-21", 232.11, 208.06),
        ("2018-11-22_17-33-32", 221.07, 212.18),
        ("2018-11-29_15-18-53", 407.20, 455.29),
        ("2018-12-05_14-25-56", 555.06, 562.79),
        ("2018-12-21_15-28-22", 594.50, 740.71),
        ("2018-12-27_15-46-23", 438.57, 428.32),
    ),
    "B6_B1": (
        ("2018-08-02_18-24-32", 266.60, 308.02),
        ("2018-08-02_18-42-03", 700.88, 752.53),
        ("2018-09-07_14-22-04", 3671.08, 7412.40),
        ("2018-09-17_14-04-30", 217.44, 263.80),
        ("2018-09-17_14-10-00", 212.35, 231.86),
        ("2018-09-17_14-14-58", 86.41, 94.67),
        ("2018-09-17_14-20-09", 218.70, 210.49),
        ("2018-09-17_15-22-19", 938.85, 1470.47),
        ("2018-09-19_14-30-53", 187.97, 311.35),
        ("2018-09-28_16-54-34", 309.82, 316.74),
        ("2018-09-28_17-05-32", 222.77, 242.95),
        ("2018-09-30_15-20-22", 371.52, 612.08),
        ("2018-10-08_14-37-26", 373.45, 643.71),
        ("2018-10-17_06-49-18", 378.22, 692.05),
        ("2018-10-25_15-52-55", 367.72, 645.10),
        ("2018-11-12_16-49-53", 382.13, 575.08),
        ("2018-11-12_16-59-51", 381.61, 552.93),
        ("2018-11-12_17-31-23", 70.27, 161.07),
        ("2018-11-12_17-49-49", 68.66, 117.61),
        ("2018-11-12_17-53-43", 192.78, 283.98),
        ("2018-11-19_14-41-17", 389.49, 636.08),
        ("2018-11-28_14-57-09", 729.83, 1124.15),
        ("2018-12-05_10-51-59", 566.95, 640.88),
        ("2018-12-17_16-16-04", 201.69, 228.10),
        ("2018-12-17_16-21-12", 504.51, 514.21),
        ("2018-12-21_17-13-26", 859.00, 1299.87),
    ),
    # Table II: lengths only; durations at 0.75 m/s.
    "joycity_F7": (("2018-09-12_14-43-45", 1056.30, 1408.0),),
    "joycity_F8": (("2018-09-12_15-38-08", 2021.57, 2695.0),),
}
KNOWN_MAPPING = {"B2_F1": "2018-09-28_15-54-50", "B6_B1": "2018-08-02_18-42-03"}


def _stamp(text: str) -> datetime:
    return datetime.strptime(text, STAMP_FORMAT)


def _random_start(rng: np.random.Generator, day: datetime) -> datetime:
    # Mostly afternoons, some mornings and evenings (Table III: 06:49 … 18:42).
    hour = float(rng.choice([7.0, 10.5, 14.5, 15.5, 16.5, 17.6], p=[0.08, 0.12, 0.3, 0.25, 0.15, 0.1]))
    seconds = int((hour + rng.uniform(-0.5, 0.5)) * 3600)
    return day + timedelta(seconds=seconds)


def _random_length(rng: np.random.Generator) -> float:
    return float(np.clip(rng.lognormal(np.log(350.0), 0.6), 40.0, 3700.0))


def _assign_roles(
    sessions: list[SessionPlan], mapping_stamp: str | None, rng: np.random.Generator
) -> list[SessionPlan]:
    """Mapping session, splits and plot flags of one location's sessions (sorted by start time)."""
    lidar = [s for s in sessions if s.groundtruth]
    mapping = None
    if len(lidar) >= 2:
        if mapping_stamp is not None:
            mapping = next(s for s in lidar if s.start_time.strftime(STAMP_FORMAT) == mapping_stamp)
        else:
            mapping = max(lidar, key=lambda s: s.length_m)
    others = [s for s in lidar if s is not mapping]
    train_count = len(others) // 4
    train_names = {others[i].name for i in rng.permutation(len(others))[:train_count].tolist()}
    out: list[SessionPlan] = []
    shown = False
    for s in sessions:
        if not s.groundtruth:
            out.append(replace(s, split=Split.TRAIN, role=Role.TEST))
        elif s is mapping:
            out.append(replace(s, split=Split.TRAIN, role=Role.MAPPING))
        elif s.name in train_names:
            out.append(replace(s, split=Split.TRAIN, role=Role.TEST))
        else:
            out.append(replace(s, split=Split.TEST, role=Role.TEST, groundtruth_in_plots=not shown))
            shown = True
    return out


def plan_paper(seed: int) -> BenchmarkPlan:
    rng = np.random.default_rng([seed, 0x7AB1E1])
    sessions: list[SessionPlan] = []
    for location, (total, with_lidar, first, last) in TABLE_I.items():
        known = KNOWN_SESSIONS.get(location, ())
        plans = [
            SessionPlan(
                name=f"{location}/{stamp}",
                location=location,
                start_time=_stamp(stamp),
                split=Split.TEST,
                role=Role.TEST,
                groundtruth=True,
                groundtruth_in_plots=False,
                length_m=length,
                duration_s=duration,
            )
            for stamp, length, duration in known
        ]
        day0 = datetime.strptime(first, "%Y-%m-%d")
        day1 = datetime.strptime(last, "%Y-%m-%d")
        span_days = (day1 - day0).days
        taken = {p.name for p in plans}
        needed = total - len(plans)
        lidar_left = with_lidar - len(plans)
        # The earliest and latest days of Table I are always used.
        random_days = [day0 + timedelta(days=int(d)) for d in rng.integers(0, span_days + 1, needed)]
        days = random_days if known else [day0, day1, *random_days][:needed]
        extra: list[SessionPlan] = []
        for k, day in enumerate(days):
            start = _random_start(rng, day)
            name = session_name(location, start)
            while name in taken:
                start += timedelta(minutes=7)
                name = session_name(location, start)
            taken.add(name)
            length = _random_length(rng)
            if location == "lvdi_B1" and k == 0:
                length = 40.0
            speed = rng.uniform(0.5, 0.9)
            extra.append(
                SessionPlan(
                    name=name,
                    location=location,
                    start_time=start,
                    split=Split.TEST,
                    role=Role.TEST,
                    groundtruth=k < lidar_left,
                    groundtruth_in_plots=False,
                    length_m=length,
                    duration_s=length / speed,
                )
            )
        ordered = sorted(plans + extra, key=lambda s: s.start_time)
        sessions += _assign_roles(ordered, KNOWN_MAPPING.get(location), rng)
    return BenchmarkPlan(
        preset="paper",
        seed=seed,
        name="segway-drive-sim-paper",
        description=(
            "Simulated Segway DRIVE benchmark shaped like the paper's Table I (8 locations, 74 sessions, "
            "2018-08 … 2018-12); lengths and durations of the sessions the paper lists follow Table III."
        ),
        locations=tuple(_LOCATIONS[name] for name in TABLE_I),
        sessions=tuple(sessions),
    )


_DEMO_LOCATIONS = {
    "B2_F1": FloorPlanShape(3, 3, (14.0, 10.0), hall=True),
    "B6_B1": FloorPlanShape(4, 3, (16.0, 12.0)),
    "lvdi_F1": FloorPlanShape(3, 2, (14.0, 10.0)),
}
_DEMO_SESSIONS: dict[str, tuple[tuple[str, float], ...]] = {
    # stamp, target length (m); the first is the mapping session, the second train, then three tests.
    "B2_F1": (
        ("2018-09-28_15-54-50", 320.0),
        ("2018-09-21_14-46-46", 220.0),
        ("2018-10-12_07-05-30", 260.0),
        ("2018-11-19_15-12-44", 300.0),
        ("2018-11-22_17-33-32", 220.0),
    ),
    "B6_B1": (
        ("2018-08-02_18-42-03", 380.0),
        ("2018-08-02_18-24-32", 200.0),
        ("2018-09-17_14-20-09", 240.0),
        ("2018-10-17_06-49-18", 330.0),
        ("2018-12-05_10-51-59", 400.0),
    ),
    "lvdi_F1": (
        ("2018-09-13_15-02-11", 260.0),
        ("2018-09-13_16-40-27", 150.0),
        ("2018-09-20_14-18-05", 210.0),
        ("2018-10-11_10-31-44", 280.0),
        ("2018-10-11_17-41-09", 180.0),
    ),
}


def plan_demo(seed: int) -> BenchmarkPlan:
    rng = np.random.default_rng([seed, 0xDE30])
    sessions: list[SessionPlan] = []
    for location, entries in _DEMO_SESSIONS.items():
        for k, (stamp, length) in enumerate(entries):
            split = Split.TRAIN if k < 2 else Split.TEST
            sessions.append(
                SessionPlan(
                    name=f"{location}/{stamp}",
                    location=location,
                    start_time=_stamp(stamp),
                    split=split,
                    role=Role.MAPPING if k == 0 else Role.TEST,
                    groundtruth=True,
                    groundtruth_in_plots=k == 2,
                    length_m=length * float(rng.uniform(0.9, 1.1)),
                    duration_s=length / float(rng.uniform(0.6, 0.85)),
                )
            )
    sessions.sort(key=lambda s: (s.location, s.start_time))
    return BenchmarkPlan(
        preset="demo",
        seed=seed,
        name="segway-drive-sim-demo",
        description="Small simulated Segway DRIVE benchmark: 3 locations, 15 sessions of a few hundred "
        "metres.",
        locations=tuple(replace(_LOCATIONS[name], shape=shape) for name, shape in _DEMO_LOCATIONS.items()),
        sessions=tuple(sessions),
    )


def plan_benchmark(preset: str, seed: int) -> BenchmarkPlan:
    if preset == "demo":
        return plan_demo(seed)
    if preset == "paper":
        return plan_paper(seed)
    raise ValueError(f"unknown preset {preset!r} (choose from {', '.join(PRESETS)})")
