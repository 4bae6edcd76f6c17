from datetime import datetime

import pytest

from app.benchmarks.naming import (
    filename_to_session,
    session_name,
    session_to_filename,
    split_session_name,
)


def test_session_filename_round_trip_replaces_slash_with_double_underscore() -> None:
    name = "joycity_F7/2018-09-12_15-38-08"
    assert session_to_filename(name) == "joycity_F7__2018-09-12_15-38-08.txt"
    assert filename_to_session("joycity_F7__2018-09-12_15-38-08.txt") == name


def test_filename_to_session_accepts_a_folder_prefix_in_the_archive() -> None:
    assert filename_to_session("results/B2_F1__2018-09-21_14-46-46.txt") == "B2_F1/2018-09-21_14-46-46"


@pytest.mark.parametrize(
    "fname",
    ["B2_F1_2018-09-21_14-46-46.txt", "B2_F1__2018-09-21_14-46-46.csv", "B2_F1__2018-13-21_14-46-46.txt"],
)
def test_filename_to_session_rejects_names_that_are_not_sessions(fname: str) -> None:
    with pytest.raises(ValueError, match=fname.replace(".", r"\.")):
        filename_to_session(fname)


def test_session_name_is_location_slash_local_start_time() -> None:
    assert session_name("B6_B1", datetime(2018, 8, 2, 18, 42, 3)) == "B6_B1/2018-08-02_18-42-03"
    assert split_session_name("B6_B1/2018-08-02_18-42-03") == ("B6_B1", datetime(2018, 8, 2, 18, 42, 3))


def test_location_names_with_double_underscore_are_refused() -> None:
    with pytest.raises(ValueError, match="invalid location"):
        session_name("B6__B1", datetime(2018, 8, 2))
    with pytest.raises(ValueError, match="not '<location>/"):
        split_session_name("B6__B1/2018-08-02_18-42-03")
