"""Archive checks on crafted zips: duplicate names, lying headers, control characters, and the size
caps, which name the limit hit; checking an upload keeps no member content."""

from __future__ import annotations

import io
import re
import struct
import zipfile

import pytest

from app.submissions.archive import ArchiveLimits, check_upload, read_zip, session_files
from app.submissions.exceptions import ArchiveTooLarge, InvalidArchive

SESSIONS = ("B2_F1/2018-10-12_07-05-30", "B2_F1/2018-11-22_17-29-21")
NAMES = ("B2_F1__2018-10-12_07-05-30.txt", "B2_F1__2018-11-22_17-29-21.txt")
LIMITS = ArchiveLimits(
    max_files=10, max_uncompressed_bytes=10_000, max_compression_ratio=200.0, max_member_bytes=6_000
)


def _zip(members: list[tuple[str, bytes]], compression: int = zipfile.ZIP_STORED) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=compression) as archive:
        for name, content in members:
            archive.writestr(name, content)
    return buffer.getvalue()


def _good() -> bytes:
    return _zip([(NAMES[0], b"1 0 0 0 0 0 0 1\n"), (NAMES[1], b"2 0 0 0 0 0 0 1\n")])


def _patch_central_size(data: bytes, member: int, size: int) -> bytes:
    """Set the uncompressed size of the `member`-th central directory entry (APPNOTE 4.3.12)."""
    at = -1
    for _ in range(member + 1):
        at = data.index(b"PK\x01\x02", at + 1)
    return data[: at + 24] + struct.pack("<L", size) + data[at + 28 :]


def _patch_directory_count(data: bytes, count: int) -> bytes:
    at = data.rindex(b"PK\x05\x06")
    return data[: at + 8] + struct.pack("<HH", count, count) + data[at + 12 :]


def test_a_good_archive_gives_its_manifest_without_contents_and_its_files() -> None:
    manifest = check_upload(io.BytesIO(_good()), "r.zip", SESSIONS, LIMITS)
    assert [(m.session, m.member) for m in manifest] == list(zip(SESSIONS, NAMES, strict=True))
    files = session_files(_good(), "r.zip", SESSIONS, LIMITS)
    assert [f.content for f in files] == [b"1 0 0 0 0 0 0 1\n", b"2 0 0 0 0 0 0 1\n"]


def test_two_members_of_the_same_name_are_refused() -> None:
    with pytest.warns(UserWarning, match="Duplicate name"):
        data = _zip([(NAMES[0], b"a\n"), (NAMES[1], b"b\n"), (NAMES[0], b"c\n")])
    with pytest.raises(InvalidArchive, match=f"archive member '{NAMES[0]}' appears twice"):
        check_upload(io.BytesIO(data), "r.zip", SESSIONS, LIMITS)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("B2_F1\x00x.txt", "NUL in the name"),
        ("B2_F1\x07.txt", "control character U+0007 in the name"),
        ("dir\x1b[31m/a.txt", "control character U+001B in the name"),
        ("a\x85.txt", "control character U+0085 in the name"),
    ],
)
def test_control_characters_in_member_names_are_refused(name: str, message: str) -> None:
    # zipfile would cut a name at NUL when writing: write a placeholder of the same length, then put
    # the raw name into both headers (the offsets stay right).
    if "\x00" in name:
        raw = name.encode("ascii")
        placeholder = b"P" * len(raw)
        data = _zip([(placeholder.decode(), b"x")]).replace(placeholder, raw)
    else:
        data = _zip([(name, b"x")])
    with pytest.raises(InvalidArchive, match=re.escape(message)):
        read_zip(data, LIMITS)


def test_a_header_declaring_more_bytes_than_the_content_holds_is_refused() -> None:
    data = _patch_central_size(_good(), 1, 50)
    with pytest.raises(
        InvalidArchive, match=rf"zip header of member '{NAMES[1]}': declares 50 bytes, the content holds 16"
    ):
        check_upload(io.BytesIO(data), "r.zip", SESSIONS, LIMITS)


def test_a_header_declaring_fewer_bytes_than_the_content_holds_is_refused() -> None:
    data = _patch_central_size(_good(), 0, 4)
    with pytest.raises(InvalidArchive, match=f"archive member '{NAMES[0]}'"):
        session_files(data, "r.zip", SESSIONS, LIMITS)


@pytest.mark.parametrize("count", [1, 3, 0xFFFE])
def test_an_end_of_directory_count_that_disagrees_with_the_directory_is_refused(count: int) -> None:
    data = _patch_directory_count(_good(), count)
    with pytest.raises(InvalidArchive, match=f"counts {count} entries .* the central directory lists 2"):
        check_upload(io.BytesIO(data), "r.zip", SESSIONS, LIMITS)


def test_a_member_over_the_per_file_cap_is_413_naming_the_limit() -> None:
    data = _zip([(NAMES[0], b"1" * 6_001), (NAMES[1], b"2\n")], zipfile.ZIP_DEFLATED)
    with pytest.raises(
        ArchiveTooLarge, match=r"expands to 6001 bytes; the limit per file \(MAX_MEMBER_BYTES\) is 6000"
    ) as refused:
        check_upload(io.BytesIO(data), "r.zip", SESSIONS, LIMITS)
    assert refused.value.status_code == 413 and refused.value.code == "archive_too_large"


def test_an_archive_over_the_total_cap_is_413_naming_the_limit() -> None:
    data = _zip([(NAMES[0], b"1" * 5_500), (NAMES[1], b"2" * 5_500)])
    with pytest.raises(
        ArchiveTooLarge, match=r"expands to 11000 bytes; the limit \(MAX_UNCOMPRESSED_BYTES\) is 10000"
    ):
        check_upload(io.BytesIO(data), "r.zip", SESSIONS, LIMITS)


def test_a_member_whose_header_understates_its_size_cannot_expand_past_the_caps() -> None:
    # A deflated bomb whose central directory claims 100 bytes: reading stops at the declared size
    # (CRC fails) instead of inflating megabytes.
    data = _patch_central_size(
        _zip([(NAMES[0], b"0" * 2_000_000), (NAMES[1], b"x\n")], zipfile.ZIP_DEFLATED), 0, 100
    )
    with pytest.raises(InvalidArchive, match=f"archive member '{NAMES[0]}'"):
        check_upload(io.BytesIO(data), "r.zip", SESSIONS, LIMITS)


def test_a_single_plain_file_over_the_cap_is_413() -> None:
    with pytest.raises(ArchiveTooLarge, match="MAX_MEMBER_BYTES"):
        check_upload(io.BytesIO(b"1 0 0 0 0 0 0 1\n" * 400), "one.txt", SESSIONS[:1], LIMITS)
    manifest = check_upload(io.BytesIO(b"1 0 0 0 0 0 0 1\n"), "one.txt", SESSIONS[:1], LIMITS)
    assert [(m.session, m.member) for m in manifest] == [(SESSIONS[0], "one.txt")]
