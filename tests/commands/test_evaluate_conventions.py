"""`drivebench evaluate` as people coming from evo and the KITTI devkit expect (issue 11): KITTI files
paired by index, times files of the wrong length, `--compat evo|tum`, repeated stamps, and
`evaluate-dir` on a benchmark folder or on estimates covering only some sessions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core import sync as evo_sync
from evo.core.units import Unit
from evo.tools import file_interface

from app.cli import main
from app.commands.evaluate import COMPAT_PRESETS
from app.scoring.formats import format_timestamps, format_trajectory, write_trajectory
from app.scoring.trajectory import Trajectory
from tests.scoring.trajgen import estimate_of, ground_truth
from tests.service_helpers import ALL_SESSIONS, TEST_SESSIONS, estimate_text, write_tiny_benchmark


def run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def kitti_pair(tmp_path: Path) -> tuple[Path, Path, Trajectory]:
    gt = ground_truth(400, seed=3)
    est = estimate_of(gt, seed=4, jitter_ns=0, noise_m=0.05, noise_rad=0.01)
    write_trajectory(tmp_path / "gt.txt", gt, "kitti")
    write_trajectory(tmp_path / "est.txt", Trajectory.create(gt.t_ns, est.positions, est.quat_xyzw), "kitti")
    return tmp_path / "gt.txt", tmp_path / "est.txt", gt


def evo_kitti(ref: Path, est: Path) -> tuple[float, float]:
    """evo_ape kitti REF EST -a and evo_rpe kitti REF EST -a (1 frame, consecutive): the RMSEs."""
    ref_path = file_interface.read_kitti_poses_file(str(ref))
    est_path = file_interface.read_kitti_poses_file(str(est))
    est_path.align(ref_path, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref_path, est_path))
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=1, delta_unit=Unit.frames)
    rpe.process_data((ref_path, est_path))
    rmse = evo_metrics.StatisticsType.rmse
    return ape.get_statistic(rmse), rpe.get_statistic(rmse)


def test_kitti_files_without_times_are_paired_by_index_as_evo_does(
    kitti_pair: tuple[Path, Path, Trajectory], capsys: pytest.CaptureFixture[str]
) -> None:
    gt_path, est_path, _ = kitti_pair
    base = ["evaluate", str(gt_path), str(est_path), "--ref-format", "kitti", "--est-format", "kitti"]
    code, out, err = run([*base, "--align", "se3", "--json"], capsys)
    assert code == 0, err
    got = json.loads(out)
    assert got["pairing"] == "index" and got["matched"] == 400
    assert got["rpe"]["unit"] == "f" and got["rpe"]["delta"] == 1.0  # evo's default for KITTI
    ate, rpe = evo_kitti(gt_path, est_path)
    assert got["ate"]["trans"]["rmse"] == pytest.approx(ate, rel=1e-9)
    # drivebench's default RPE pairs every pose; evo's the consecutive chain from the estimate
    code, out, _ = run([*base, "--compat", "evo", "--align", "se3", "--json"], capsys)
    assert json.loads(out)["rpe"]["trans"]["rmse"] == pytest.approx(rpe, rel=1e-9)
    code, out, _ = run(base, capsys)
    assert code == 0 and "paired by index" in out
    # distances work without times; seconds do not
    code, out, _ = run([*base, "--rpe-delta", "5", "--rpe-unit", "m", "--json"], capsys)
    assert code == 0 and json.loads(out)["rpe"]["unit"] == "m"
    code, _, err = run([*base, "--rpe-unit", "s"], capsys)
    assert code == 2 and err.startswith("error: ") and "paired by index" in err and "--rpe-unit" in err


def test_kitti_files_of_different_lengths_cannot_be_paired_by_index(
    kitti_pair: tuple[Path, Path, Trajectory], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt_path, est_path, _ = kitti_pair
    short = tmp_path / "short.txt"
    short.write_text("".join(est_path.read_text().splitlines(keepends=True)[:399]))
    code, _, err = run(
        ["evaluate", str(gt_path), str(short), "--ref-format", "kitti", "--est-format", "kitti"], capsys
    )
    assert code == 2 and err.count("\n") == 1
    assert "399 poses" in err and "400" in err and "same number of poses" in err


def test_a_times_file_longer_than_its_poses_is_an_error(
    kitti_pair: tuple[Path, Path, Trajectory], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Today a longer times file was silently cut, pairing the wrong poses.
    gt_path, est_path, gt = kitti_pair
    short = tmp_path / "short.txt"
    short.write_text("".join(est_path.read_text().splitlines(keepends=True)[:391]))
    times = tmp_path / "times.txt"
    times.write_text(format_timestamps(gt.t_ns))
    base = ["evaluate", str(gt_path), str(short), "--ref-format", "kitti", "--est-format", "kitti"]
    code, _, err = run([*base, "--times", str(times)], capsys)
    assert code == 2 and err.startswith(f"error: {times}: 400 timestamps but {short} has 391 poses")
    # the same times for both files of equal length: fine
    code, out, _ = run(
        ["evaluate", str(gt_path), str(est_path), *base[3:], "--times", str(times), "--json"], capsys
    )
    assert code == 0 and json.loads(out)["pairing"] == "time"


def test_compat_evo_sets_evos_defaults_and_matches_evo(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt = ground_truth(600, seed=5)
    est = estimate_of(gt, seed=6)
    write_trajectory(tmp_path / "gt.txt", gt)
    write_trajectory(tmp_path / "est.txt", est)
    pair = [str(tmp_path / "gt.txt"), str(tmp_path / "est.txt")]
    code, out, _ = run(["evaluate", *pair, "--compat", "evo", "--json"], capsys)
    got = json.loads(out)
    assert code == 0 and got["alignment"]["method"] == "none"
    assert got["rpe"]["delta"] == 1.0 and got["rpe"]["unit"] == "f"
    # evo_ape tum / evo_rpe tum with their defaults (no alignment, 10 ms, 1 frame, consecutive)
    ref = file_interface.read_tum_trajectory_file(pair[0])
    est_evo = file_interface.read_tum_trajectory_file(pair[1])
    ref, est_evo = evo_sync.associate_trajectories(ref, est_evo, max_diff=0.01)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est_evo))
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=1, delta_unit=Unit.frames)
    rpe.process_data((ref, est_evo))
    rmse = evo_metrics.StatisticsType.rmse
    assert got["ate"]["trans"]["rmse"] == pytest.approx(ape.get_statistic(rmse), rel=1e-9)
    assert got["rpe"]["trans"]["rmse"] == pytest.approx(rpe.get_statistic(rmse), rel=1e-9)
    # the preset equals its flags written out, and an explicit flag overrides it
    flags = ["--align", "none", "--association", "nearest", "--max-diff", "0.01", "--rpe-delta", "1"]
    flags += ["--rpe-unit", "f", "--rpe-pairs", "consecutive", "--rpe-pairs-from", "est"]
    _, spelled, _ = run(["evaluate", *pair, *flags, "--json"], capsys)
    assert json.loads(spelled) == got
    _, out, _ = run(
        ["evaluate", *pair, "--compat", "evo", "--rpe-delta", "3", "--align", "se3", "--json"], capsys
    )
    overridden = json.loads(out)
    assert overridden["rpe"]["delta"] == 3.0 and overridden["alignment"]["method"] == "se3"
    assert overridden["matched"] == got["matched"]  # the rest of the preset still applies


def test_compat_tum_sets_the_tum_scripts_defaults(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt = ground_truth(300, seed=7)
    write_trajectory(tmp_path / "gt.txt", gt)
    write_trajectory(tmp_path / "est.txt", estimate_of(gt, seed=8))
    code, out, _ = run(
        ["evaluate", str(tmp_path / "gt.txt"), str(tmp_path / "est.txt"), "--compat", "tum"], capsys
    )
    assert code == 0
    assert "alignment   se3" in out and "one-to-one, max diff 0.02 s" in out and "(1 s, all, from est)" in out
    assert COMPAT_PRESETS["tum"]["align"] == "se3"


def test_repeated_stamps_are_refused_naming_the_option_and_kept_on_request(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt = ground_truth(300, seed=9)
    text = format_trajectory(gt).splitlines(keepends=True)
    text.insert(101, text[100])  # a repeated stamp, as in TUM fr2_desk's ground truth
    (tmp_path / "gt.txt").write_text("".join(text))
    write_trajectory(tmp_path / "est.txt", estimate_of(gt, seed=10))
    pair = [str(tmp_path / "gt.txt"), str(tmp_path / "est.txt")]
    code, _, err = run(["evaluate", *pair], capsys)
    assert code == 2 and err.startswith(f"error: {pair[0]}:102: duplicate timestamp")
    assert "--duplicate-stamps keep-first" in err and err.count("\n") == 1
    for policy in ("keep-first", "keep-last"):
        code, out, _ = run(["evaluate", *pair, "--duplicate-stamps", policy, "--json"], capsys)
        assert code == 0 and json.loads(out)["matched"] == 300


def test_evaluate_dir_on_a_benchmark_folder_skips_sessions_without_an_estimate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bench = write_tiny_benchmark(tmp_path / "bench")
    est_dir = tmp_path / "est"
    est_dir.mkdir()
    scored = TEST_SESSIONS[0]
    name = scored.replace("/", "__")
    (est_dir / f"{name}.txt").write_text(estimate_text(ALL_SESSIONS.index(scored)))
    code, out, err = run(["evaluate-dir", str(bench), str(est_dir), "--json"], capsys)
    assert code == 0, err  # skipped sessions are not failures
    report = json.loads(out)
    assert list(report["sequences"]) == [name] and report["sequences"][name]["matched"] > 0
    others = sorted(s.replace("/", "__") for s in ALL_SESSIONS if s != scored)
    assert sorted(report["skipped"]) == others
    assert all("no estimate file" in why for why in report["skipped"].values())
    assert report["aggregate"]["failed"] == 0 and report["aggregate"]["skipped"] == 2
    code, out, _ = run(["evaluate-dir", str(bench), str(est_dir)], capsys)
    assert code == 0 and "1 scored, 0 failed, 2 skipped" in out
    assert all(f"{other}  skipped: no estimate file" in out for other in others)


def test_evaluate_dir_on_a_public_copy_skips_hidden_ground_truth(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bench = write_tiny_benchmark(tmp_path / "bench")
    code, _, err = run(["dataset", "export-public", str(bench), str(tmp_path / "public")], capsys)
    assert code == 0, err
    est_dir = tmp_path / "est"
    est_dir.mkdir()
    for session in ALL_SESSIONS:
        (est_dir / f"{session.replace('/', '__')}.txt").write_text(estimate_text(ALL_SESSIONS.index(session)))
    code, out, err = run(["evaluate-dir", str(tmp_path / "public"), str(est_dir), "--json"], capsys)
    assert code == 0, err
    report = json.loads(out)
    hidden = sorted(s.replace("/", "__") for s in TEST_SESSIONS)
    assert sorted(report["skipped"]) == hidden
    assert all("no ground truth" in why for why in report["skipped"].values())
    assert list(report["sequences"]) == [ALL_SESSIONS[0].replace("/", "__")]
    assert "unmatched_estimates" not in report  # the test sessions' estimates are not strangers


def test_evaluate_dir_with_estimates_for_some_sequences_skips_the_rest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ref_dir, est_dir = tmp_path / "ref", tmp_path / "est"
    ref_dir.mkdir()
    est_dir.mkdir()
    for k in range(3):
        gt = ground_truth(300, seed=30 + k)
        write_trajectory(ref_dir / f"seq{k}.txt", gt)
        if k == 0:
            write_trajectory(est_dir / f"seq{k}.txt", estimate_of(gt, seed=40))
    code, out, _ = run(["evaluate-dir", str(ref_dir), str(est_dir), "--json"], capsys)
    report = json.loads(out)
    assert (
        code == 0 and list(report["sequences"]) == ["seq0"] and sorted(report["skipped"]) == ["seq1", "seq2"]
    )
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = run(["evaluate-dir", str(ref_dir), str(empty)], capsys)
    assert code == 2 and "no sequence has both a reference" in err


def test_index_pairing_is_exact_on_clean_input() -> None:
    # the synthetic times of index pairing are whole seconds: no pose associates with a neighbour
    from app.commands.evaluate import INDEX_STEP_NS

    assert max(p["max_diff"] for p in COMPAT_PRESETS.values()) * 1e9 * 2 < INDEX_STEP_NS
    assert np.int64(INDEX_STEP_NS) == 1_000_000_000
