"""The scorer against evo (test-only dependency), DESIGN.md §4.5 / §8.

With evo's options (`nearest` association within 10 ms, consecutive pairs measured on the estimate,
or the reference with `--pairs_from_reference`), every statistic of ATE and RPE (translation and
angle in degrees) equals evo's to 1e-9 relative, for files written in every format and read by both
programs' own readers (DRIVE files, which evo cannot read, are compared through the same data in TUM).
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core import sync as evo_sync
from evo.core import trajectory as evo_trajectory
from evo.tools import file_interface

from app.cli import main
from app.scoring.evaluation import TrajectoryEvaluation, evaluate_trajectory
from app.scoring.formats import format_timestamps, read_timestamps, read_trajectory, write_trajectory
from app.scoring.metrics import Stats
from app.scoring.options import EvaluationOptions
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth

REL = 1e-9
STAT_KEYS = ("rmse", "mean", "median", "std", "min", "max")
N_POSES = 700


def assert_stats_equal(mine: Stats, evo_stats: dict[str, float], n_evo: int) -> None:
    assert mine.n == n_evo
    for key in STAT_KEYS:
        assert getattr(mine, key) == pytest.approx(evo_stats[key], rel=REL, abs=1e-15), key


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path, Path | None]]:
    """(ref file, est file, times file) per format; the estimate is scaled by 1.04 for sim3."""
    root = tmp_path_factory.mktemp("evo")
    ref = ground_truth(N_POSES, seed=11)
    est = estimate_of(ref, seed=12, scale=1.04, noise_m=0.04, noise_rad=0.02)
    out: dict[str, tuple[Path, Path, Path | None]] = {}
    for fmt, suffix in (("tum", "txt"), ("euroc", "csv"), ("drive", "txt")):
        write_trajectory(root / f"ref_{fmt}.{suffix}", ref, fmt)
        write_trajectory(root / f"est_{fmt}.{suffix}", est, fmt)
        out[fmt] = (root / f"ref_{fmt}.{suffix}", root / f"est_{fmt}.{suffix}", None)
    # KITTI rows are images: the same times for both files, written to a times file in seconds.
    est_on_ref_times = Trajectory.create(ref.t_ns, est.positions, est.quat_xyzw)
    write_trajectory(root / "ref_kitti.txt", ref, "kitti")
    write_trajectory(root / "est_kitti.txt", est_on_ref_times, "kitti")
    (root / "times.txt").write_text(format_timestamps(ref.t_ns, "s"))
    out["kitti"] = (root / "ref_kitti.txt", root / "est_kitti.txt", root / "times.txt")
    return out


def evo_pair(
    fmt: str, ref_path: Path, est_path: Path
) -> tuple[evo_trajectory.PosePath3D, evo_trajectory.PosePath3D]:
    if fmt == "kitti":
        return file_interface.read_kitti_poses_file(str(ref_path)), file_interface.read_kitti_poses_file(
            str(est_path)
        )
    if fmt == "euroc":
        ref = file_interface.read_euroc_csv_trajectory(str(ref_path))
        est = file_interface.read_euroc_csv_trajectory(str(est_path))
    else:
        # DRIVE is not an evo format: evo reads the TUM twin of the same data.
        twin = {"tum": "tum", "drive": "tum"}[fmt]
        ref = file_interface.read_tum_trajectory_file(str(ref_path).replace(f"_{fmt}", f"_{twin}"))
        est = file_interface.read_tum_trajectory_file(str(est_path).replace(f"_{fmt}", f"_{twin}"))
    return evo_sync.associate_trajectories(ref, est, max_diff=0.01)


def ours(fmt: str, paths: tuple[Path, Path, Path | None], options: EvaluationOptions) -> TrajectoryEvaluation:
    ref_path, est_path, times = paths
    times_ns = read_timestamps(times) if times is not None else None
    ref = read_trajectory(ref_path, fmt, times_ns=times_ns)
    est = read_trajectory(est_path, fmt, times_ns=times_ns)
    return evaluate_trajectory(ref, est, options)


RPE_CASES = [("f", 1), ("f", 10), ("m", 2.0), ("m", 5.0)]


@pytest.mark.parametrize("fmt", ["tum", "euroc", "kitti", "drive"])
@pytest.mark.parametrize("align", ["none", "se3", "sim3"])
def test_ate_and_rpe_equal_evo(
    fmt: str, align: str, files: dict[str, tuple[Path, Path, Path | None]]
) -> None:
    ref_path, est_path, _ = files[fmt]
    evo_ref, evo_est = evo_pair(fmt, ref_path, est_path)
    if align != "none":
        evo_est.align(evo_ref, correct_scale=align == "sim3")
    checked = 0
    for unit, delta in RPE_CASES:
        for pairs in ("consecutive", "all"):
            for pairs_from in ("est", "ref"):
                options = EvaluationOptions(
                    align=align,
                    association="nearest",
                    max_diff_s=0.01,
                    rpe_delta=delta,
                    rpe_unit=unit,
                    rpe_pairs=pairs,
                    rpe_pairs_from=pairs_from,
                )
                result = ours(fmt, files[fmt], options)
                assert result.matched == evo_ref.num_poses
                if checked == 0:
                    for relation, mine in (
                        (evo_metrics.PoseRelation.translation_part, result.ate_trans),
                        (evo_metrics.PoseRelation.rotation_angle_deg, result.ate_rot_deg),
                    ):
                        ape = evo_metrics.APE(relation)
                        ape.process_data((evo_ref, evo_est))
                        assert_stats_equal(mine, ape.get_all_statistics(), ape.error.size)
                for relation, mine in (
                    (evo_metrics.PoseRelation.translation_part, result.rpe.trans),
                    (evo_metrics.PoseRelation.rotation_angle_deg, result.rpe.rot_deg),
                ):
                    rpe = evo_metrics.RPE(
                        relation,
                        delta=delta,
                        delta_unit=evo_metrics.Unit.frames if unit == "f" else evo_metrics.Unit.meters,
                        all_pairs=pairs == "all",
                        pairs_from_reference=pairs_from == "ref",
                    )
                    rpe.process_data((evo_ref, evo_est))
                    assert_stats_equal(mine, rpe.get_all_statistics(), rpe.error.size)
                checked += 1
    assert checked == len(RPE_CASES) * 4


def test_sim3_scale_equals_evo(files: dict[str, tuple[Path, Path, Path | None]]) -> None:
    ref_path, est_path, _ = files["tum"]
    evo_ref, evo_est = evo_pair("tum", ref_path, est_path)
    r, t, s = evo_est.align(evo_ref, correct_scale=True)
    result = ours(
        "tum", files["tum"], EvaluationOptions(align="sim3", association="nearest", max_diff_s=0.01)
    )
    assert result.alignment.scale == pytest.approx(s, rel=REL)
    np.testing.assert_allclose(result.alignment.rotation, r, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.alignment.translation, t, rtol=REL, atol=1e-12)
    assert result.alignment.scale == pytest.approx(1 / 1.04, rel=1e-2)


def test_origin_alignment_equals_evo_align_origin(files: dict[str, tuple[Path, Path, Path | None]]) -> None:
    ref_path, est_path, _ = files["tum"]
    evo_ref, evo_est = evo_pair("tum", ref_path, est_path)
    evo_est.align_origin(evo_ref)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((evo_ref, evo_est))
    result = ours(
        "tum", files["tum"], EvaluationOptions(align="origin", association="nearest", max_diff_s=0.01)
    )
    assert_stats_equal(result.ate_trans, ape.get_all_statistics(), ape.error.size)


def _evo_cli(tool: str, args: list[str], tmp_path: Path) -> dict[str, float]:
    out = tmp_path / f"{tool}.zip"
    env = dict(os.environ, HOME=str(tmp_path))  # evo writes its settings under $HOME
    subprocess.run(
        [str(Path(sys.executable).parent / tool), *args, "--save_results", str(out), "--no_warnings"],
        check=True,
        capture_output=True,
        env=env,
        timeout=300,
    )
    with zipfile.ZipFile(out) as archive:
        stats: dict[str, float] = json.loads(archive.read("stats.json"))
        stats["n"] = float(np.load(io.BytesIO(archive.read("error_array.npy"))).size)
    return stats


def _drivebench_json(args: list[str], capsys: pytest.CaptureFixture[str]) -> dict[str, object]:
    assert main(["evaluate", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    ("evo_args", "our_args"),
    [
        (["-a"], ["--align", "se3"]),
        (["-as"], ["--align", "sim3"]),
    ],
)
def test_evo_command_lines_agree_with_drivebench_evaluate(
    evo_args: list[str],
    our_args: list[str],
    files: dict[str, tuple[Path, Path, Path | None]],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    ref_path, est_path, _ = files["tum"]
    evo_like = ["--association", "nearest", "--max-diff", "0.01", "--rpe-pairs-from", "est"]
    common = [str(ref_path), str(est_path), *evo_like, *our_args]
    ape = _evo_cli("evo_ape", ["tum", str(ref_path), str(est_path), *evo_args], tmp_path)
    rpe = _evo_cli(
        "evo_rpe",
        ["tum", str(ref_path), str(est_path), *evo_args, "-d", "3", "-u", "m", "--all_pairs"],
        tmp_path,
    )
    ours_json = _drivebench_json(
        [*common, "--rpe-delta", "3", "--rpe-unit", "m", "--rpe-pairs", "all"], capsys
    )
    ate = ours_json["ate"]["trans"]  # type: ignore[index]
    rel = ours_json["rpe"]["trans"]  # type: ignore[index]
    for key in STAT_KEYS:
        assert ate[key] == pytest.approx(ape[key], rel=REL), key
        assert rel[key] == pytest.approx(rpe[key], rel=REL), key
    assert ate["n"] == ape["n"] and rel["n"] == rpe["n"]
