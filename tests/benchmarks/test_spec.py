from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from app.benchmarks.errors import InvalidBenchmarkFile, UnknownTrack
from app.benchmarks.spec import (
    BenchmarkSpec,
    CalibrationSpec,
    Split,
    TrackKind,
    dump_yaml_model,
    load_benchmark_spec,
    parse_yaml_model,
)
from app.scoring.geometry import T_C_CP
from tests.service_helpers import calibration as calibration_dict


def _session(name: str, split: str, role: str = "test", **extra: Any) -> dict[str, Any]:
    location, stamp = name.split("/")
    day, clock = stamp.split("_")
    return {
        "name": name,
        "location": location,
        "split": split,
        "role": role,
        "start_time": f"{day}T{clock.replace('-', ':')}",
        **extra,
    }


def minimal_spec() -> dict[str, Any]:
    return {
        "name": "tiny",
        "version": "1",
        "locations": [{"name": "B2_F1"}, {"name": "B6_B1"}],
        "sessions": [
            _session("B2_F1/2018-09-28_15-54-50", "train", "mapping"),
            _session("B2_F1/2018-10-12_07-05-30", "test"),
            _session("B2_F1/2018-11-22_17-29-21", "test"),
            _session("B6_B1/2018-08-02_18-24-32", "test"),
            _session("B6_B1/2018-08-03_10-00-00", "train", groundtruth=False),
        ],
        "tracks": [
            {"name": "odometry", "kind": "odometry"},
            {"name": "mapping", "kind": "mapping"},
            {"name": "place-recognition", "kind": "place-recognition"},
        ],
    }


def _problem(data: dict[str, Any]) -> str:
    with pytest.raises(InvalidBenchmarkFile) as info:
        parse_yaml_model(yaml.safe_dump(data), BenchmarkSpec, source="bench/benchmark.yaml")
    return str(info.value)


def test_track_defaults_follow_design_section_5() -> None:
    spec = BenchmarkSpec.model_validate(minimal_spec())
    odometry, mapping, placerec = spec.tracks
    assert (odometry.alignment, odometry.rank_by, odometry.higher_is_better) == ("posyaw", "t_err_pct", False)
    assert (mapping.alignment, mapping.monocular_alignment, mapping.rank_by) == ("se3", "sim3", "ate_rmse_m")
    assert (placerec.rank_by, placerec.higher_is_better) == ("n_tp_per_m", True)
    assert odometry.rpe_delta == 2.0 and odometry.rpe_unit == "s" and odometry.max_diff_s == 0.02
    assert odometry.drift_lengths_m == (10.0, 20.0, 50.0, 100.0, 200.0)


def test_default_track_sessions_are_test_split_sessions_with_ground_truth() -> None:
    spec = BenchmarkSpec.model_validate(minimal_spec())
    expected = ("B2_F1/2018-10-12_07-05-30", "B2_F1/2018-11-22_17-29-21", "B6_B1/2018-08-02_18-24-32")
    assert spec.track_sessions(spec.track("odometry")) == expected
    # B6_B1 has no mapping session, so it has no place-recognition pair.
    assert spec.placerec_pairs(spec.track("place-recognition")) == (
        ("B2_F1/2018-09-28_15-54-50", "B2_F1/2018-10-12_07-05-30"),
        ("B2_F1/2018-09-28_15-54-50", "B2_F1/2018-11-22_17-29-21"),
    )


def test_unknown_key_is_an_error_naming_the_item_and_field() -> None:
    data = minimal_spec()
    data["sessions"][1]["splt"] = "test"
    message = _problem(data)
    assert message.startswith("bench/benchmark.yaml: ")
    assert "sessions[1] (B2_F1/2018-10-12_07-05-30).splt: Extra inputs are not permitted" in message


def test_bad_enum_value_names_the_field_path() -> None:
    data = minimal_spec()
    data["sessions"][3]["split"] = "val"
    assert "sessions[3] (B6_B1/2018-08-02_18-24-32).split: Input should be 'train' or 'test'" in _problem(
        data
    )


def test_session_name_must_match_location_and_start_time() -> None:
    data = minimal_spec()
    data["sessions"][1]["start_time"] = "2018-10-12T07:05:31"
    assert "does not match the name's 2018-10-12_07-05-30" in _problem(data)
    data = minimal_spec()
    data["sessions"][1]["location"] = "B6_B1"
    assert "does not start with its location 'B6_B1'" in _problem(data)


def test_second_mapping_session_of_a_location_is_refused() -> None:
    data = minimal_spec()
    data["sessions"][1]["role"] = "mapping"
    assert "already has the mapping session B2_F1/2018-09-28_15-54-50" in _problem(data)


def test_track_listing_a_session_without_ground_truth_is_refused() -> None:
    data = minimal_spec()
    data["tracks"][0]["sessions"] = ["B6_B1/2018-08-03_10-00-00"]
    assert "tracks[0] (odometry).sessions: 'B6_B1/2018-08-03_10-00-00' has no ground truth" in _problem(data)


def test_rank_metric_must_suit_the_track_kind() -> None:
    data = minimal_spec()
    data["tracks"][0]["rank_by"] = "n_tp_per_m"
    assert "tracks[0] (odometry): rank_by 'n_tp_per_m' is not one of" in _problem(data)


def test_drift_lengths_must_increase() -> None:
    data = minimal_spec()
    data["tracks"][0]["drift_lengths_m"] = [20, 10]
    assert "tracks[0] (odometry).drift_lengths_m: values must be strictly increasing" in _problem(data)


def test_yaml_syntax_error_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "benchmark.yaml"
    path.write_text("name: x\nversion: [1\n")
    with pytest.raises(InvalidBenchmarkFile, match=r"benchmark\.yaml: line 3: not valid YAML"):
        load_benchmark_spec(path)


def test_spec_dump_round_trips_exactly() -> None:
    spec = BenchmarkSpec.model_validate(minimal_spec())
    text = dump_yaml_model(spec)
    again = parse_yaml_model(text, BenchmarkSpec, source="x")
    assert again == spec
    assert dump_yaml_model(again) == text
    assert again.session("B6_B1/2018-08-03_10-00-00").split is Split.TRAIN
    assert again.track("mapping").kind is TrackKind.MAPPING


def test_unknown_track_lists_the_known_ones() -> None:
    spec = BenchmarkSpec.model_validate(minimal_spec())
    with pytest.raises(UnknownTrack, match="tracks: odometry, mapping, place-recognition"):
        spec.track("slam")


def test_track_builds_the_scorers_evaluation_options() -> None:
    from app.scoring.options import Alignment, AssociationMethod, EvaluationOptions

    spec = BenchmarkSpec.model_validate(minimal_spec())
    assert spec.track("odometry").evaluation_options() == EvaluationOptions()
    mapping = spec.track("mapping")
    assert mapping.evaluation_options().align is Alignment.SE3
    assert mapping.evaluation_options(monocular=True).align is Alignment.SIM3
    assert mapping.evaluation_options().association is AssociationMethod.ONE_TO_ONE


def _calibration_problem(data: dict[str, Any]) -> str:
    with pytest.raises(InvalidBenchmarkFile) as info:
        parse_yaml_model(yaml.safe_dump(data), CalibrationSpec, source="calibration.yaml")
    return str(info.value)


def test_calibration_accepts_the_paper_frames_and_returns_arrays() -> None:
    calibration = parse_yaml_model(yaml.safe_dump(calibration_dict()), CalibrationSpec, source="c")
    np.testing.assert_array_equal(calibration.matrix("T_C_Cp"), T_C_CP)
    assert calibration.matrix("T_VC")[:3, 3].tolist() == [0.2, 0.0, 0.8]
    assert calibration.camera.fov_deg == 166.5 and calibration.imu.rate_hz == 200.0


def test_calibration_rejects_a_non_rigid_transform() -> None:
    data = calibration_dict()
    data["T_VC"][0][0] = 1.5
    assert "T_VC: rotation block is not a proper rotation (orthonormal, det +1)" in _calibration_problem(data)


def test_calibration_rejects_a_pseudo_camera_other_than_the_papers() -> None:
    data = calibration_dict()
    data["T_C_Cp"] = np.eye(4).tolist()
    assert "T_C_Cp: T_C_Cp must be the paper's convention" in _calibration_problem(data)


def test_calibration_needs_four_equidistant_coefficients() -> None:
    data = calibration_dict()
    data["camera"]["distortion_coeffs"] = [0.1]
    assert "camera: equidistant distortion needs 4 coefficients" in _calibration_problem(data)


def test_place_recognition_track_builds_the_scorers_options() -> None:
    from app.scoring.placerec import PlaceRecMode, PlaceRecOptions

    data = minimal_spec()
    data["tracks"][2]["place_recognition"] = {"mode": "strict", "interval_m": 10.0}
    track = BenchmarkSpec.model_validate(data).track("place-recognition")
    options = track.placerec_options()
    assert options == PlaceRecOptions(mode=PlaceRecMode.STRICT, interval_m=10.0, gravity_deg=15.0)
    assert BenchmarkSpec.model_validate(minimal_spec()).track("place-recognition").placerec_options() == (
        PlaceRecOptions()
    )


def test_place_recognition_track_refuses_an_alignment() -> None:
    data = minimal_spec()
    data["tracks"][2]["alignment"] = "se3"
    assert "tracks[2] (place-recognition): a place-recognition track has no trajectory alignment" in _problem(
        data
    )


def test_rules_are_per_benchmark_with_a_per_track_override() -> None:
    data = minimal_spec()
    data["rules"] = {"max_per_day": 5, "max_per_month": 40}
    data["tracks"][1]["rules"] = {"max_per_day": 1, "max_per_month": 4, "min_gap_s": 0}
    spec = BenchmarkSpec.model_validate(data)
    assert spec.rules_for(spec.track("odometry")).max_per_day == 5
    assert spec.rules_for(spec.track("mapping")).max_per_month == 4
    data["rules"] = {"max_per_day": 5, "max_per_month": 4}
    assert "rules: max_per_month must be at least max_per_day" in _problem(data)
