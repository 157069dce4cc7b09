"""Files in and out: inputs read through one checked door, outputs that never damage what the
user's path names, and reports written as a set.

Inputs (:func:`read_input`): the path is stat'ed first; anything but a regular file (a FIFO, a
device, a folder, a socket) is refused with one line, and so is a file over the size limit;
at most ``limit + 1`` bytes are ever read, so a file that grows or never ends cannot hang the
tool or fill the memory.

Outputs the user names (``--csv``, ``--plot``):

* A regular file is replaced atomically: the content goes to a short temporary name in the same
  folder, then ``os.replace`` renames it into place, so a reader never sees half a CSV or PNG.
  A replaced file keeps its mode; a new one gets the mode the umask gives (like any tool).
* A symlink is followed: the file it points to is what gets written.
* Anything else that exists at the path (a device, a FIFO, a socket, a folder) is refused:
  replacing ``/dev/null`` or a FIFO by a regular file is damage, not output.
* A read-only file is refused unless ``overwrite=True`` (the CLI's ``--force``).
* The temporary file is removed on any error, on Ctrl-C (KeyboardInterrupt) and on SIGTERM
  (the CLI turns it into SystemExit), so nothing is left behind.

:func:`check_output` runs the same checks before any work, so a bad path fails in milliseconds,
not after minutes of simulation.

Reports (:class:`ReportFolder`): a command that writes several files into an output folder
names them all up front. Before any work the folder is created if needed and checked, and so is
every name in it: a symlink there is refused (the tool chose the name, so it never writes
through a link someone planted), and so are a FIFO, a device, a folder and a read-only file
(unless ``--force``). The files are then written into a temporary folder inside it and moved
into place together only once all are written, so an error, Ctrl-C or SIGTERM leaves the old
report whole, never old and new files mixed.
"""

from __future__ import annotations

import contextvars
import os
import shutil
import signal
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from .errors import InputError

#: whether read-only targets may be replaced (the CLI's ``--force``); a context variable
OVERWRITE: contextvars.ContextVar[bool] = contextvars.ContextVar("a4wd1_overwrite", default=False)

#: figure formats by extension (matplotlib's names)
FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}

#: the prefix of every temporary name the tool makes (files and folders)
TEMP_PREFIX = ".a4wd1-"


def show(path: str | os.PathLike, width: int = 120) -> str:
    """``path`` quoted for a message, its middle elided when it is longer than ``width`` (the
    file's own name kept whole when it is short enough)."""
    text = os.fspath(path) if isinstance(path, (str, os.PathLike)) else str(path)
    text = text if isinstance(text, str) else os.fsdecode(text)
    if len(text) > width:
        tail = max(20, min(len(os.path.basename(text)) + 1, width // 2))
        text = f"{text[: width - tail - 5]}...{text[-tail:]} ({len(text)} characters)"
    return repr(text)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"),
                       (stat.S_ISLNK, "a symlink"), (stat.S_ISREG, "a file")):
        if test(mode):
            return name
    return "not a regular file"


def _os_message(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _path_text(path: object, what: str) -> str:
    """The path as a string; a non-path, bytes or an empty name is refused."""
    if isinstance(path, (bytes, bytearray)) or not isinstance(path, (str, os.PathLike)):
        raise InputError(f"{what} {path!r}: expected a file name")
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip() or "\0" in text:
        raise InputError(f"{what} {show(text)}: expected a file name")
    return text


def read_input(path: str | os.PathLike, limit: int, what: str = "input file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them; ``what`` names the file
    in the messages (``"parameter file"``). Anything but a regular file is refused before it is
    opened, a file over ``limit`` bytes before it is read."""
    name = _path_text(path, what)
    try:
        st = os.stat(name)
    except OSError as exc:
        raise InputError(f"cannot read {what} {show(name)}: {_os_message(exc)}") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"cannot read {what} {show(name)}: it is {_kind(st.st_mode)}, not a regular file")
    if st.st_size > limit:
        raise InputError(f"{what} {show(name)} is {st.st_size} bytes: over the limit of {limit} bytes")
    try:
        # non-blocking: a FIFO swapped in after the stat must not block the open
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"cannot read {what} {show(name)}: {_os_message(exc)}") from None
    chunks: list[bytes] = []
    size = 0
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise InputError(f"cannot read {what} {show(name)}: it is {_kind(mode)}, not a regular file")
        while size <= limit:
            block = os.read(fd, limit + 1 - size)
            if not block:
                break
            chunks.append(block)
            size += len(block)
    except OSError as exc:
        raise InputError(f"cannot read {what} {show(name)}: {_os_message(exc)}") from None
    finally:
        os.close(fd)
    if size > limit:
        raise InputError(f"{what} {show(name)} is over the limit of {limit} bytes")
    return b"".join(chunks)


def _check_parent(raw: Path, parent: Path) -> None:
    """Refuse a path whose folder is missing, is not a folder, or lies under a file."""
    try:
        st = os.stat(parent)
    except FileNotFoundError:
        raise InputError(f"cannot write {show(raw)}: folder {show(parent)} does not exist") from None
    except NotADirectoryError:
        raise InputError(f"cannot write {show(raw)}: a part of {show(parent)} is a file, not a folder") from None
    if not stat.S_ISDIR(st.st_mode):
        raise InputError(f"cannot write {show(raw)}: {show(parent)} is {_kind(st.st_mode)}, not a folder")


def check_output(path: str | os.PathLike, overwrite: bool | None = None, suffixes: tuple[str, ...] | None = None) -> Path:
    """The real path that writing ``path`` will replace, after every check (see the module doc).

    ``suffixes``: the extensions allowed (e.g. the figure formats); another one is refused.
    """
    overwrite = OVERWRITE.get() if overwrite is None else overwrite
    text = _path_text(path, "output path")
    raw = Path(text)
    if raw.name in ("", ".", "..") or text.endswith(os.sep):
        raise InputError(f"output path {show(text)}: expected a file name")
    if suffixes is not None and raw.suffix.lower() not in suffixes:
        raise InputError(f"cannot write {show(raw)}: unknown file type {raw.suffix or '(none)'!r}; "
                         f"use one of {', '.join(suffixes)}")
    try:
        p = Path(os.path.realpath(raw)) if raw.is_symlink() else raw
        parent = p.parent if str(p.parent) else Path(".")
        _check_parent(raw, parent)
        try:
            st = os.stat(p)
        except FileNotFoundError:
            st = None
    except OSError as exc:
        raise InputError(f"cannot write {show(raw)}: {_os_message(exc)}") from None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            raise InputError(f"cannot write {show(raw)}: it is {_kind(st.st_mode)}, not a regular file; "
                             "refusing to replace it")
        if not (st.st_mode & 0o222) and not overwrite:
            raise InputError(f"cannot write {show(raw)}: the file is read-only; remove it or pass --force")
    if not os.access(parent, os.W_OK):
        raise InputError(f"cannot write {show(raw)}: folder {show(parent)} is not writable")
    return p


def atomic_write(path: str | os.PathLike, write: Callable[[str], object], overwrite: bool | None = None) -> None:
    """Call ``write(tmp_path)`` on a temporary file beside the target, then rename it into place."""
    p = check_output(path, overwrite)
    try:
        mode = stat.S_IMODE(os.stat(p).st_mode)  # a replaced file keeps its mode
    except FileNotFoundError:
        mode = 0o666 & ~_umask()  # a new one gets what the umask gives
    tmp = None
    try:
        # a short temporary name: a long target name must not make the temporary one too long
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=TEMP_PREFIX, suffix=".tmp")
        os.close(fd)
        write(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise InputError(f"cannot write {show(path)}: {_os_message(exc)}") from None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_text(path: str | os.PathLike, text: str, overwrite: bool | None = None) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"), overwrite)


def figure_format(path: str | os.PathLike) -> str:
    """The matplotlib format of a figure path, from its extension; an unknown one is refused."""
    suffix = Path(path).suffix.lower()
    try:
        return FIGURE_FORMATS[suffix]
    except KeyError:
        raise InputError(f"cannot write figure {show(path)}: unknown file type {suffix or '(none)'!r}; "
                         f"use one of {', '.join(FIGURE_FORMATS)}") from None


def prepare_folder(path: str | os.PathLike) -> Path:
    """Create the output folder ``path`` if needed; refuse one that cannot be used: a file or
    anything but a folder there, a symlink to nothing, a name the system refuses, no write access."""
    text = _path_text(path, "output folder")
    p = Path(text)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
        if os.path.islink(p):
            raise InputError(f"cannot use {show(p)} as the output folder: it is a symlink to "
                             f"{show(os.readlink(p))}, which does not exist") from None
    except NotADirectoryError:
        raise InputError(f"cannot use {show(p)} as the output folder: a part of it is a file, not a folder") from None
    except OSError as exc:
        raise InputError(f"cannot use {show(p)} as the output folder: {_os_message(exc)}") from None
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise InputError(f"cannot use {show(p)} as the output folder: it is {_kind(st.st_mode)}, not a folder")
    if st is None:
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create folder {show(p)}: {_os_message(exc)}") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(f"cannot write into folder {show(p)}: not writable")
    return p


#: the signals held back while a report's files are moved into place (a few renames)
_HELD = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP")) if s is not None)


class ReportFolder:
    """The output folder of a report and the names of every file the report writes in it.

    Creating it checks the folder and each name (see the module doc) before any work; then
    :meth:`path` gives where to write each file (inside a temporary folder), and :meth:`commit`
    moves them all into place. Used as a context manager, the temporary folder is removed on any
    exit, so an error or an interruption before the commit leaves the folder as it was::

        with ReportFolder(out, ("report.md", "fig.png")) as rep:
            ...  # the work
            save(rep.path("fig.png"))
            rep.write_text("report.md", text)
            rep.commit()
    """

    def __init__(self, folder: str | os.PathLike, names: Iterable[str], overwrite: bool | None = None):
        self.names = tuple(names)
        for name in self.names:
            if (not isinstance(name, str) or name in ("", ".", "..") or os.sep in name or "/" in name
                    or name.startswith(TEMP_PREFIX)):
                raise ValueError(f"report file name {name!r}: expected a plain file name")
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"report file names {self.names}: each must be given once")
        self.overwrite = OVERWRITE.get() if overwrite is None else overwrite
        self.folder = prepare_folder(folder)
        self._stage: Path | None = None
        self.check()

    def check(self) -> None:
        """Refuse the report if any of its names in the folder cannot be replaced safely."""
        for name in self.names:
            target = self.folder / name
            try:
                st = os.lstat(target)
            except FileNotFoundError:
                continue
            except OSError as exc:
                raise InputError(f"cannot write {show(target)}: {_os_message(exc)}") from None
            if stat.S_ISLNK(st.st_mode):
                raise InputError(f"cannot write {show(target)}: it is a symlink, and a report never writes "
                                 "through a link in its folder; remove it")
            if not stat.S_ISREG(st.st_mode):
                raise InputError(f"cannot write {show(target)}: it is {_kind(st.st_mode)}, not a regular file; "
                                 "refusing to replace it")
            if not (st.st_mode & 0o222) and not self.overwrite:
                raise InputError(f"cannot write {show(target)}: the file is read-only; remove it or pass --force")

    def path(self, name: str) -> Path:
        """Where to write the report's file ``name`` (in the temporary folder)."""
        if name not in self.names:
            raise ValueError(f"{name!r} is not one of the report's files {self.names}")
        if self._stage is None:
            try:
                self._stage = Path(tempfile.mkdtemp(dir=self.folder, prefix=TEMP_PREFIX))
            except OSError as exc:
                raise InputError(f"cannot write into folder {show(self.folder)}: {_os_message(exc)}") from None
        return self._stage / name

    def write_text(self, name: str, text: str) -> None:
        self.path(name).write_text(text, encoding="utf-8")

    def commit(self) -> None:
        """Move every file into place, once all are written; the old ones stay if any check fails."""
        stage = self._stage
        written = set(os.listdir(stage)) if stage is not None else set()
        if written != set(self.names):
            raise RuntimeError(f"report in {self.folder}: wrote {sorted(written)}, declared {sorted(self.names)}")
        assert stage is not None
        self.check()  # again: minutes may have passed since the work began
        umask = 0o666 & ~_umask()
        for name in self.names:
            try:
                mode = stat.S_IMODE(os.stat(self.folder / name).st_mode)  # a replaced file keeps its mode
            except FileNotFoundError:
                mode = umask
            os.chmod(stage / name, mode)
        held = _hold_signals()
        try:
            for name in self.names:
                os.replace(stage / name, self.folder / name)  # a rename replaces a link, never follows it
        except OSError as exc:
            raise InputError(f"cannot write into folder {show(self.folder)}: {_os_message(exc)}") from None
        finally:
            _release_signals(held)
        self.discard()

    def discard(self) -> None:
        """Remove the temporary folder and whatever is in it."""
        if self._stage is not None:
            shutil.rmtree(self._stage, ignore_errors=True)
            self._stage = None

    def __enter__(self) -> ReportFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()


def _hold_signals() -> set | None:
    try:
        return signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    except (AttributeError, OSError, ValueError):  # no POSIX signal masks here
        return None


def _release_signals(previous: set | None) -> None:
    if previous is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
