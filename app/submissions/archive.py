"""Safe reading of submission archives (DESIGN §6).

An upload is a zip with one `<session>.txt` per session of the track (`/` in session names →
`__`; members may sit in one folder), or, for a track with a single session, one plain text file.
Refused, with a message naming the member: absolute paths, `..` components, backslashes, symbolic
links and other non-regular members, encrypted members, nested archives, more members than
`max_files`, a declared or actual uncompressed total above `max_uncompressed_bytes`, a member whose
compression ratio exceeds `max_compression_ratio`; then a missing session file or an unexpected
one (both listed). Decompression reads at most the declared size + 1 byte per member, so a header
that lies about its size cannot expand beyond the limit.
"""

from __future__ import annotations

import io
import stat
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from app.benchmarks.naming import filename_to_session, session_to_filename
from app.benchmarks.service import track_rules
from app.core.settings import Settings
from app.models import Track
from app.submissions.exceptions import InvalidArchive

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


@dataclass(frozen=True)
class ArchiveLimits:
    max_files: int
    max_uncompressed_bytes: int
    max_compression_ratio: float


@dataclass(frozen=True)
class SessionFile:
    session: str
    member: str
    content: bytes


def _check_member_name(name: str) -> None:
    if "\\" in name:
        raise InvalidArchive(f"archive member {name!r}: backslashes are not allowed in paths")
    if name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        raise InvalidArchive(f"archive member {name!r}: absolute paths are not allowed")
    if any(part == ".." for part in name.split("/")):
        raise InvalidArchive(f"archive member {name!r}: '..' is not allowed in paths")
    if "\0" in name:
        raise InvalidArchive(f"archive member {name!r}: NUL in the name")


def _ignored(name: str) -> bool:
    return name.startswith(IGNORED_PREFIXES) or name.rsplit("/", 1)[-1] in IGNORED_BASENAMES


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, budget: int) -> bytes:
    limit = min(info.file_size, budget)
    out = io.BytesIO()
    with archive.open(info) as stream:
        while chunk := stream.read(READ_CHUNK):
            out.write(chunk)
            if out.tell() > limit:
                raise InvalidArchive(
                    f"archive member {info.filename!r}: expands beyond its declared size or the "
                    "uncompressed-size limit"
                )
    return out.getvalue()


def read_zip(data: bytes, limits: ArchiveLimits) -> dict[str, bytes]:
    """The regular members of a zip (name → content) after every safety check above."""
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, OSError) as exc:
        raise InvalidArchive(f"not a readable zip archive ({exc})") from None
    with archive:
        infos = [i for i in archive.infolist() if not i.is_dir() and not _ignored(i.filename)]
        if len(infos) > limits.max_files:
            raise InvalidArchive(
                f"the archive holds {len(infos)} files; at most {limits.max_files} are allowed"
            )
        declared = 0
        for info in infos:
            name = info.filename
            _check_member_name(name)
            # Unix mode in the high 16 bits; the file-type bits are absent in many writers' entries.
            file_type = stat.S_IFMT((info.external_attr >> 16) & 0xFFFF)
            if file_type and file_type != stat.S_IFREG:
                kind = "a symbolic link" if file_type == stat.S_IFLNK else "not a regular file"
                raise InvalidArchive(f"archive member {name!r} is {kind}")
            if info.flag_bits & 0x1:
                raise InvalidArchive(f"archive member {name!r} is encrypted")
            if name.lower().endswith(ARCHIVE_SUFFIXES):
                raise InvalidArchive(f"archive member {name!r}: nested archives are not allowed")
            ratio = info.file_size / max(info.compress_size, 1)
            if info.file_size > 1024 and ratio > limits.max_compression_ratio:
                raise InvalidArchive(
                    f"archive member {name!r}: compression ratio {ratio:.0f} exceeds "
                    f"{limits.max_compression_ratio:g}"
                )
            declared += info.file_size
        if declared > limits.max_uncompressed_bytes:
            raise InvalidArchive(
                f"the archive expands to {declared} bytes; "
                f"at most {limits.max_uncompressed_bytes} are allowed"
            )
        members: dict[str, bytes] = {}
        budget = limits.max_uncompressed_bytes
        for info in infos:
            try:
                content = _read_member(archive, info, budget)
            except (zipfile.BadZipFile, EOFError, NotImplementedError, RuntimeError) as exc:
                raise InvalidArchive(
                    f"archive member {info.filename!r} cannot be extracted ({exc})"
                ) from None
            budget -= len(content)
            if content.startswith(ARCHIVE_MAGICS):
                raise InvalidArchive(f"archive member {info.filename!r}: nested archives are not allowed")
            members[info.filename] = content
        return members


def session_files(
    data: bytes, filename: str, sessions: Sequence[str], limits: ArchiveLimits
) -> list[SessionFile]:
    """One `SessionFile` per session of the track, in `sessions` order, from an uploaded file."""
    if zipfile.is_zipfile(io.BytesIO(data)):
        members = read_zip(data, limits)
    elif len(sessions) == 1:
        if len(data) > limits.max_uncompressed_bytes:
            raise InvalidArchive(f"{filename}: larger than {limits.max_uncompressed_bytes} bytes")
        if data.startswith(ARCHIVE_MAGICS):
            raise InvalidArchive(
                f"{filename}: a compressed file that is not a zip; upload a zip or plain text"
            )
        return [
            SessionFile(
                session=sessions[0], member=filename or session_to_filename(sessions[0]), content=data
            )
        ]
    else:
        raise InvalidArchive(
            f"{filename}: not a zip archive; this track needs one file per session "
            f"({len(sessions)} sessions, e.g. {session_to_filename(sessions[0])})"
        )
    wanted = set(sessions)
    found: dict[str, tuple[str, bytes]] = {}
    unexpected: list[str] = []
    for member, content in members.items():
        try:
            session = filename_to_session(member)
        except ValueError:
            unexpected.append(member)
            continue
        if session not in wanted:
            unexpected.append(member)
            continue
        if session in found:
            raise InvalidArchive(
                f"archive members {found[session][0]!r} and {member!r} are both for {session}"
            )
        found[session] = (member, content)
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
    return [SessionFile(session=s, member=found[s][0], content=found[s][1]) for s in sessions]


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
    )
