"""Safe reading of submission archives (DESIGN §6), as streams with caps.

An upload is a zip with one `<session>.txt` per session of the track (`/` in session names →
`__`; members may sit in one folder), or, for a track with a single session, one plain text file.

Refused (422 `invalid_archive`, naming the member): absolute paths, `..` components, backslashes,
NUL or other control characters in a name, two members of the same name, symbolic links and other
non-regular members, encrypted members, nested archives (by name or by content), a central directory
whose entry count disagrees with the end-of-directory record, a member whose content is not the
size its header declares (or fails its CRC), more members than `max_files`, a member whose
compression ratio exceeds `max_compression_ratio`; then a missing session file or an unexpected one
(both listed). Refused with 413 `archive_too_large`, naming the limit: a member above
`max_member_bytes` or an archive above `max_uncompressed_bytes` uncompressed, whether the headers
declare it or the content turns out larger while it is read.

Members are decompressed as streams of `READ_CHUNK` bytes and never beyond the caps: the API checks
an upload with `check_upload`, which keeps no member content at all (only the manifest), and the
worker reads the contents with `session_files`, which holds at most `max_uncompressed_bytes`.
"""

from __future__ import annotations

import io
import re
import stat
import struct
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any, BinaryIO

from app.benchmarks.naming import filename_to_session, session_to_filename
from app.benchmarks.service import track_rules
from app.core.settings import Settings
from app.models import Track
from app.submissions.exceptions import ArchiveTooLarge, InvalidArchive

ARCHIVE_SUFFIXES = (".zip", ".tar", ".gz", ".tgz", ".bz2", ".xz", ".7z", ".rar", ".zst")
ARCHIVE_MAGICS = (
    b"PK\x03\x04",
    b"\x1f\x8b",
    b"BZh",
    b"\xfd7zXZ",
    b"7z\xbc\xaf",
    b"Rar!",
    b"\x28\xb5\x2f\xfd",
)
IGNORED_PREFIXES = ("__MACOSX/",)
IGNORED_BASENAMES = (".DS_Store", "Thumbs.db")
READ_CHUNK = 1 << 16
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")

# End-of-central-directory records (APPNOTE 4.3.16, 4.3.14, 4.3.15).
_EOCD = struct.Struct("<4s4H2LH")
_EOCD_SIGNATURE = b"PK\x05\x06"
_ZIP64_LOCATOR = struct.Struct("<4sLQL")
_ZIP64_LOCATOR_SIGNATURE = b"PK\x06\x07"
_ZIP64_EOCD = struct.Struct("<4sQ2H2L4Q")
_ZIP64_EOCD_SIGNATURE = b"PK\x06\x06"
_MAX_COMMENT = 0xFFFF

ZIP_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    struct.error,
    EOFError,
    NotImplementedError,  # an unsupported zip version or compression method
    RuntimeError,
    OSError,
    ValueError,
)
"""What zipfile (and zlib under it) raise on damaged input: found by the hypothesis tests."""


@dataclass(frozen=True)
class ArchiveLimits:
    max_files: int
    max_uncompressed_bytes: int
    max_compression_ratio: float
    max_member_bytes: int


@dataclass(frozen=True)
class SessionMember:
    session: str
    member: str


@dataclass(frozen=True)
class SessionFile:
    session: str
    member: str
    content: bytes


def check_member_name(name: str) -> None:
    """Raise InvalidArchive when `name` is not a safe relative member path."""
    found = _CONTROL.search(name)
    if found is not None:
        what = "NUL" if found.group() == "\0" else f"control character U+{ord(found.group()):04X}"
        raise InvalidArchive(f"archive member {name!r}: {what} in the name")
    if "\\" in name:
        raise InvalidArchive(f"archive member {name!r}: backslashes are not allowed in paths")
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        raise InvalidArchive(f"archive member {name!r}: absolute paths are not allowed")
    if any(part == ".." for part in name.split("/")):
        raise InvalidArchive(f"archive member {name!r}: '..' is not allowed in paths")


def _ignored(name: str) -> bool:
    return name.startswith(IGNORED_PREFIXES) or name.rsplit("/", 1)[-1] in IGNORED_BASENAMES


def _size_of(fp: BinaryIO) -> int:
    fp.seek(0, io.SEEK_END)
    return fp.tell()


def _directory_count(fp: BinaryIO) -> tuple[int, int] | None:
    """(entries on this disk, entries in total) from the end-of-directory record (zip64 when the
    classic one says 0xFFFF); None when no record is found (zipfile then refuses the file)."""
    size = _size_of(fp)
    tail_start = max(0, size - _EOCD.size - _MAX_COMMENT)
    fp.seek(tail_start)
    tail = fp.read()
    at = tail.rfind(_EOCD_SIGNATURE)
    if at < 0 or len(tail) - at < _EOCD.size:
        return None
    _sig, disk, _cd_disk, on_disk, total, _cd_size, _cd_offset, _comment = _EOCD.unpack_from(tail, at)
    if disk not in (0, 0xFFFF):
        raise InvalidArchive("multi-disk (split) zip archives are not supported")
    if 0xFFFF not in (on_disk, total):
        return on_disk, total
    locator_at = tail_start + at - _ZIP64_LOCATOR.size
    if locator_at < 0:
        raise InvalidArchive("zip header: the end-of-directory record says zip64 but has no zip64 locator")
    fp.seek(locator_at)
    locator = fp.read(_ZIP64_LOCATOR.size)
    if len(locator) < _ZIP64_LOCATOR.size or not locator.startswith(_ZIP64_LOCATOR_SIGNATURE):
        raise InvalidArchive("zip header: the end-of-directory record says zip64 but has no zip64 locator")
    _sig, _disk, record_offset, _disks = _ZIP64_LOCATOR.unpack(locator)
    fp.seek(record_offset)
    record = fp.read(_ZIP64_EOCD.size)
    if len(record) < _ZIP64_EOCD.size or not record.startswith(_ZIP64_EOCD_SIGNATURE):
        raise InvalidArchive("zip header: the zip64 end-of-directory record is missing")
    fields = _ZIP64_EOCD.unpack(record)
    return int(fields[6]), int(fields[7])


def _open_zip(fp: BinaryIO) -> zipfile.ZipFile:
    try:
        archive = zipfile.ZipFile(fp)
    except ZIP_ERRORS as exc:
        raise InvalidArchive(f"not a readable zip archive ({exc})") from None
    counts = _directory_count(fp)
    listed = len(archive.infolist())
    if counts is not None and (counts[0] != listed or counts[1] != listed):
        archive.close()
        raise InvalidArchive(
            f"zip header: the end-of-directory record counts {counts[1]} entries "
            f"({counts[0]} on this disk) but the central directory lists {listed}"
        )
    return archive


def _checked_members(archive: zipfile.ZipFile, limits: ArchiveLimits) -> list[zipfile.ZipInfo]:
    """The regular, not ignored members after every header check (module docstring)."""
    seen: set[str] = set()
    for info in archive.infolist():
        name = info.filename
        # zipfile cuts a name at its first NUL; the name as stored is `orig_filename`.
        check_member_name(info.orig_filename)
        if name in seen:
            raise InvalidArchive(f"archive member {name!r} appears twice: an ambiguous archive")
        seen.add(name)
    infos = [i for i in archive.infolist() if not i.is_dir() and not _ignored(i.filename)]
    if len(infos) > limits.max_files:
        raise InvalidArchive(f"the archive holds {len(infos)} files; at most {limits.max_files} are allowed")
    declared = 0
    for info in infos:
        name = info.filename
        # Unix mode in the high 16 bits; the file-type bits are absent in many writers' entries.
        file_type = stat.S_IFMT((info.external_attr >> 16) & 0xFFFF)
        if file_type and file_type != stat.S_IFREG:
            kind = "a symbolic link" if file_type == stat.S_IFLNK else "not a regular file"
            raise InvalidArchive(f"archive member {name!r} is {kind}")
        if info.flag_bits & 0x1:
            raise InvalidArchive(f"archive member {name!r} is encrypted")
        if name.lower().endswith(ARCHIVE_SUFFIXES):
            raise InvalidArchive(f"archive member {name!r}: nested archives are not allowed")
        if info.file_size > limits.max_member_bytes:
            raise ArchiveTooLarge(
                f"archive member {name!r} expands to {info.file_size} bytes; the limit per file "
                f"(MAX_MEMBER_BYTES) is {limits.max_member_bytes}"
            )
        ratio = info.file_size / max(info.compress_size, 1)
        if info.file_size > 1024 and ratio > limits.max_compression_ratio:
            raise InvalidArchive(
                f"archive member {name!r}: compression ratio {ratio:.0f} exceeds "
                f"{limits.max_compression_ratio:g}"
            )
        declared += info.file_size
    if declared > limits.max_uncompressed_bytes:
        raise ArchiveTooLarge(
            f"the archive expands to {declared} bytes; the limit (MAX_UNCOMPRESSED_BYTES) is "
            f"{limits.max_uncompressed_bytes}"
        )
    return infos


def _stream_member(
    archive: zipfile.ZipFile, info: zipfile.ZipInfo, limits: ArchiveLimits, budget: int
) -> Iterator[bytes]:
    """The member's content in chunks; never decompresses more than its declared size + one chunk,
    its cap or what is left of the archive's `budget`. Raises when the content is not what the
    header declares."""
    name = info.filename
    read = 0
    try:
        with archive.open(info) as stream:
            while chunk := stream.read(READ_CHUNK):
                if read == 0 and chunk.startswith(ARCHIVE_MAGICS):
                    raise InvalidArchive(f"archive member {name!r}: nested archives are not allowed")
                read += len(chunk)
                if read > limits.max_member_bytes:
                    raise ArchiveTooLarge(
                        f"archive member {name!r} expands beyond the limit per file "
                        f"(MAX_MEMBER_BYTES) of {limits.max_member_bytes} bytes"
                    )
                if read > budget:
                    raise ArchiveTooLarge(
                        f"the archive expands beyond the limit (MAX_UNCOMPRESSED_BYTES) of "
                        f"{limits.max_uncompressed_bytes} bytes at member {name!r}"
                    )
                if read > info.file_size:
                    raise InvalidArchive(
                        f"zip header of member {name!r}: declares {info.file_size} bytes, the content "
                        "is larger"
                    )
                yield chunk
    except ZIP_ERRORS as exc:
        raise InvalidArchive(f"archive member {name!r} cannot be extracted ({exc})") from None
    if read != info.file_size:
        raise InvalidArchive(
            f"zip header of member {name!r}: declares {info.file_size} bytes, the content holds {read}"
        )


def _members(fp: BinaryIO, limits: ArchiveLimits, *, keep: bool) -> Iterator[tuple[str, bytes]]:
    """(name, content) of every checked member, streamed; `keep=False` yields empty contents."""
    with _open_zip(fp) as archive:
        budget = limits.max_uncompressed_bytes
        for info in _checked_members(archive, limits):
            parts: list[bytes] = []
            for chunk in _stream_member(archive, info, limits, budget):
                budget -= len(chunk)
                if keep:
                    parts.append(chunk)
            yield info.filename, b"".join(parts)


def read_zip(data: bytes | BinaryIO, limits: ArchiveLimits) -> dict[str, bytes]:
    """The regular members of a zip (name → content) after every safety check above."""
    fp = io.BytesIO(data) if isinstance(data, bytes | bytearray) else data
    return dict(_members(fp, limits, keep=True))


def _match_sessions(members: Sequence[str], filename: str, sessions: Sequence[str]) -> dict[str, str]:
    """session → member; raises naming the missing and unexpected files."""
    wanted = set(sessions)
    found: dict[str, str] = {}
    unexpected: list[str] = []
    for member in members:
        try:
            session = filename_to_session(member)
        except ValueError:
            unexpected.append(member)
            continue
        if session not in wanted:
            unexpected.append(member)
            continue
        if session in found:
            raise InvalidArchive(f"archive members {found[session]!r} and {member!r} are both for {session}")
        found[session] = member
    missing = [s for s in sessions if s not in found]
    if missing or unexpected:
        parts = []
        if missing:
            shown = ", ".join(session_to_filename(s) for s in missing[:10])
            more = f" and {len(missing) - 10} more" if len(missing) > 10 else ""
            parts.append(f"missing {len(missing)} session file(s): {shown}{more}")
        if unexpected:
            shown = ", ".join(unexpected[:10])
            more = f" and {len(unexpected) - 10} more" if len(unexpected) > 10 else ""
            parts.append(f"unexpected file(s): {shown}{more}")
        raise InvalidArchive(f"{filename}: " + "; ".join(parts))
    return found


def _single_file(fp: BinaryIO, filename: str, limits: ArchiveLimits) -> None:
    size = _size_of(fp)
    cap = min(limits.max_member_bytes, limits.max_uncompressed_bytes)
    if size > cap:
        raise ArchiveTooLarge(f"{filename}: {size} bytes; the limit per file (MAX_MEMBER_BYTES) is {cap}")
    fp.seek(0)
    if fp.read(8).startswith(ARCHIVE_MAGICS):
        raise InvalidArchive(f"{filename}: a compressed file that is not a zip; upload a zip or plain text")


def _not_a_zip(filename: str, sessions: Sequence[str]) -> InvalidArchive:
    return InvalidArchive(
        f"{filename}: not a zip archive; this track needs one file per session "
        f"({len(sessions)} sessions, e.g. {session_to_filename(sessions[0])})"
    )


def check_upload(
    source: BinaryIO, filename: str, sessions: Sequence[str], limits: ArchiveLimits
) -> list[SessionMember]:
    """The manifest (one `SessionMember` per session, in `sessions` order) of an uploaded file
    (seekable), after every check of the module docstring. Member contents are streamed through
    and dropped: checking an upload holds one chunk of it at a time."""
    source.seek(0)
    if zipfile.is_zipfile(source):
        names = [name for name, _ in _members(source, limits, keep=False)]
        found = _match_sessions(names, filename, sessions)
        return [SessionMember(session=s, member=found[s]) for s in sessions]
    if len(sessions) != 1:
        raise _not_a_zip(filename, sessions)
    _single_file(source, filename, limits)
    return [SessionMember(session=sessions[0], member=filename or session_to_filename(sessions[0]))]


def session_files(
    data: bytes | BinaryIO, filename: str, sessions: Sequence[str], limits: ArchiveLimits
) -> list[SessionFile]:
    """One `SessionFile` per session of the track, in `sessions` order, from an uploaded file
    (the same checks as `check_upload`; holds at most `max_uncompressed_bytes` of content)."""
    fp = io.BytesIO(data) if isinstance(data, bytes | bytearray) else data
    fp.seek(0)
    if zipfile.is_zipfile(fp):
        members = read_zip(fp, limits)
        found = _match_sessions(list(members), filename, sessions)
        return [SessionFile(session=s, member=found[s], content=members[found[s]]) for s in sessions]
    if len(sessions) != 1:
        raise _not_a_zip(filename, sessions)
    _single_file(fp, filename, limits)
    fp.seek(0)
    return [
        SessionFile(
            session=sessions[0], member=filename or session_to_filename(sessions[0]), content=fp.read()
        )
    ]


def archive_limits(settings: Settings, track: Track) -> tuple[int, ArchiveLimits]:
    """(max upload bytes, archive limits): the stricter of the server settings and the track's rules."""
    rules = track_rules(track)

    def stricter(setting: float, key: str) -> Any:
        # A limit the stored rules do not state leaves the server setting alone.
        return min(setting, getattr(rules, key)) if key in rules.model_fields_set else setting

    return int(stricter(settings.max_upload_bytes, "max_upload_bytes")), ArchiveLimits(
        max_files=int(stricter(settings.max_archive_files, "max_files")),
        max_uncompressed_bytes=int(stricter(settings.max_uncompressed_bytes, "max_uncompressed_bytes")),
        max_compression_ratio=float(stricter(settings.max_compression_ratio, "max_compression_ratio")),
        max_member_bytes=int(stricter(settings.max_member_bytes, "max_member_bytes")),
    )
