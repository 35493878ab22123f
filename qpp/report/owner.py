"""Where a report may be written: only a folder the report owns, never a fuller report replaced by surprise, and
never half of one.

A report folder holds `MARKER` (JSON: the status of every section). `check_owner` lets the report write into a
folder that does not exist, is empty, holds the marker, or holds a REPORT.md of a report written before markers
existed; anything else (a project folder, one holding a live MLflow store, ``report.out=.``) is refused with one
line. `going` names the sections that the folder's report has and the new one would not (its experiments not
run or not selected in this store, or refused): `build_report` refuses to replace it unless forced.
`write_atomically` fills a temporary folder beside ``<out>`` that then replaces ``<out>`` (files the report
does not make, not in `OWNED`, are carried over), so an error never leaves a half-written report. The replacement
is one atomic exchange of the two folders (Linux's ``renameat2(RENAME_EXCHANGE)``): a kill at any moment leaves one
whole ``<out>``, the old report or the new. Where the file system has no exchange, it is two renames (``<out>``
aside to ``.<out>.old-*``, the new one in): a kill between them leaves no ``<out>`` until `recover`, run first by
every report, puts the old one back. `recover` also removes what killed reports left (``.<out>.tmp-*``,
``.<out>.old-*``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from qpp.report.load import ReportError

__all__ = ["ABSENT", "MARKER", "OWNED", "check_owner", "going", "marker_text", "present_sections", "recover",
           "write_atomically"]

MARKER = ".qpp-report.json"
"""The file that marks a folder as a report's (written with every report)."""

OWNED = ("REPORT.md", "figures", "tables", MARKER)
"""What the report writes in ``<out>``; anything else there is kept."""

ABSENT = ("not run", "no finished runs", "not selected", "refused", "failed")
"""Section statuses that mean the section holds no results."""

_ABSENT_TEXT = ("**Not run:**", "**No FINISHED runs**", "Not in this report (report.experiments", "**Refused:**",
                "**Could not be built:**")
"""How a section without results reads in REPORT.md (for a report written before the marker existed)."""

_TITLE = "# Reproduction report:"


def present_sections(folder: Path) -> dict[str, str] | None:
    """Section title -> status of the report in `folder` (its marker, else its REPORT.md); None if it has none."""
    marker = folder / MARKER
    if marker.is_file():
        try:
            data = json.loads(marker.read_text(encoding="utf-8"))
            return {str(k): str(v) for k, v in data.get("sections", {}).items()}
        except (OSError, ValueError, AttributeError):
            return {}
    report = folder / "REPORT.md"
    try:
        text = report.read_text(encoding="utf-8") if report.is_file() else ""
    except OSError:
        return None
    if not text.startswith(_TITLE):
        return None
    found = {}
    for part in re.split(r"\n(?=## )", text)[1:]:
        title = part.splitlines()[0][3:].strip()
        found[title] = "not run" if any(t in part for t in _ABSENT_TEXT) else "ok"
    return found


def check_owner(out: Path) -> None:
    """ReportError (one line) unless the report may write `out` (see the module doc)."""
    out = Path(out).absolute()
    here = Path.cwd().absolute()
    if out == here or out in here.parents or out == Path.home() or out == Path(out.anchor):
        raise ReportError(f"report.out={out}: refusing to replace the current folder, one of its parents or the "
                          "home folder; give a folder of its own, e.g. report.out=reports")
    if not out.exists() or (out.is_dir() and not any(out.iterdir())):
        return
    if not out.is_dir():
        raise ReportError(f"cannot write the report to {out}: it exists and is not a folder")
    if present_sections(out) is None:
        names = ", ".join(sorted(p.name for p in out.iterdir())[:5])
        raise ReportError(f"report.out={out}: the folder holds files that are not a report's ({names}); the report "
                          f"replaces its folder, so it writes only into an empty folder or a previous report's "
                          f"(with {MARKER})")


def going(out: Path, sections: Sequence[Any]) -> list[str]:
    """Titles of the sections with results in the report at `out` that the new `sections` have none of."""
    old = present_sections(Path(out)) if Path(out).is_dir() else None
    if not old:
        return []
    new = {s.title: s.status for s in sections}
    return [t for t, status in old.items() if status not in ABSENT and t in new and new[t] in ABSENT]


def marker_text(sections: Sequence[Any]) -> str:
    return json.dumps({"sections": {s.title: s.status for s in sections}}, indent=1) + "\n"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def exchange(a: Path, b: Path) -> bool:
    """Swap the folders `a` and `b` in one atomic step (``renameat2(RENAME_EXCHANGE)``); False where the system or
    the file system has no such call (nothing changed), OSError for another failure."""
    try:
        call = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    call.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if call(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, getattr(errno, "ENOTSUP", errno.EOPNOTSUPP)):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive flock on `folder` itself (no lock file): one report at a time replaces a report there."""
    try:
        import fcntl

        fd = os.open(folder, os.O_RDONLY)
    except (ImportError, OSError):  # pragma: no cover - not POSIX, or an unreadable folder: unlocked
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _leftovers(out: Path) -> list[Path]:
    """The folders a killed `write_atomically` of `out` left beside it, newest first."""
    pattern = re.compile(rf"\.{re.escape(out.name)}\.(tmp|old)-[A-Za-z0-9_]+")
    found = [p for p in out.parent.iterdir() if pattern.fullmatch(p.name) and p.is_dir() and not p.is_symlink()]
    return sorted(found, key=lambda p: p.stat().st_mtime, reverse=True)


def recover(out: Path) -> str | None:
    """Undo what a killed report left beside `out`: with `out` missing, the newest report set aside
    (``.<out>.old-*``) is put back; every other leftover is removed (``.<out>.tmp-*``, and ``.<out>.old-*`` that hold
    a report). Returns a line saying what was restored, else None."""
    out = Path(out).absolute()
    if not out.parent.is_dir():
        return None
    restored = None
    with _folder_lock(out.parent):
        left = _leftovers(out)
        if not out.exists():
            for old in left:
                if ".old-" in old.name and present_sections(old) is not None:
                    os.rename(old, out)
                    restored = f"restored the report {out} that a killed report had set aside ({old.name})"
                    break
        for path in _leftovers(out):
            if ".tmp-" in path.name or present_sections(path) is not None:  # an .old-* only when a report
                shutil.rmtree(path, ignore_errors=True)
    return restored


def write_atomically(out: Path, fill: Callable[[Path], Any]) -> Any:
    """Call ``fill(tmp)`` on a temporary folder beside `out`, then put it in place of `out` (see the module doc),
    holding a lock on the folder of `out` throughout (another report's `recover` never takes this one's folder
    for a leftover).

    Files in an existing `out` that are not in OWNED are copied over first. OSError -> ReportError (one
    line); on any error the temporary folder is removed and `out` is left as it was.
    """
    out = Path(out).absolute()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists() and not out.is_dir():
            raise ReportError(f"cannot write the report to {out}: it exists and is not a folder")
    except OSError as e:
        raise ReportError(f"cannot write the report to {out}: {e.strerror or e}") from None
    with _folder_lock(out.parent):
        return _replace(out, fill)


def _replace(out: Path, fill: Callable[[Path], Any]) -> Any:
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as e:
        raise ReportError(f"cannot write the report to {out}: {e.strerror or e}") from None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        result = fill(tmp)
        if out.exists():
            for item in out.iterdir():
                if item.name in OWNED:
                    continue
                if item.is_dir() and not item.is_symlink():
                    shutil.copytree(item, tmp / item.name, symlinks=True)
                else:
                    shutil.copy2(item, tmp / item.name, follow_symlinks=False)
            if exchange(tmp, out):  # out is the new report, tmp the old one
                shutil.rmtree(tmp, ignore_errors=True)
                return result
            trash = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
            os.rename(out, trash)
            try:
                os.rename(tmp, out)
            except OSError:
                os.rename(trash, out)
                raise
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(tmp, out)
        return result
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise ReportError(f"cannot write the report to {out}: {e.strerror or e}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
