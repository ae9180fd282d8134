"""Writing outputs whole or not at all: one file (:func:`write_file`) or a set of files that
changes as one (:func:`write_set`). Every file rodplan writes goes through here.

A set (the four files of ``rodplan plan``, the files of ``rodplan benchmark`` or ``experiment``)
is written into a fresh directory beside the output directory, and that directory is then
swapped in for the old one in one step (Linux ``renameat2(RENAME_EXCHANGE)``: at every moment
the output directory holds either the whole old set or the whole new one, whatever happens to
the process; where the exchange is not available, two renames with SIGINT and SIGTERM held
back between them). What else the old directory holds is carried over: files as hard links
made before the swap (copies where links cannot be made), subdirectories moved just after it.
Nothing that rodplan did not write is deleted: a file of the old set that the new set does
not have (``drop``, e.g. path.csv after a run that found no path) is removed only if the
directory's manifest ``.rodplan.json`` records that rodplan wrote it, with the same contents
(SHA-256); otherwise it is carried over too.

On an error or a signal while writing (``rodplan.cli`` turns SIGTERM into
:class:`~rodplan.errors.Terminated`), the fresh directory or temporary file is removed and the
old outputs are left as they were. Failures of the file system (read-only, full, missing
directory) raise :class:`OutputError`, one line naming the path and the reason.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import hashlib
import json
import os
import shutil
import signal
import stat
import tempfile
from collections.abc import Callable

from .errors import InvalidInputError, RodplanError

#: the manifest of a directory rodplan wrote a set into: {name: sha256 of the contents}
MANIFEST = ".rodplan.json"

Writer = Callable[[str], None]


class OutputError(RodplanError):
    """An output could not be written (the message names the path and the system's reason)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _os_error(path: str, e: OSError) -> OutputError:
    return OutputError(f"cannot write {path}: {e.strerror or e}")


@contextlib.contextmanager
def _signals_held():
    """SIGINT and SIGTERM wait until the block is done, then take effect as usual.

    Python runs signal handlers in the main thread whichever thread the signal reached, so
    the handlers themselves are swapped for ones that only take note (a signal mask would
    cover the calling thread only); outside the main thread nothing can be done and nothing
    is changed.
    """
    pending: list[int] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    try:
        saved = {s: signal.signal(s, lambda sig, frame: pending.append(sig)) for s in sigs}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
        for s in dict.fromkeys(pending):
            signal.raise_signal(s)


def write_file(path, writer: Writer, option: str | None = None) -> str:
    """writer(temp) writes the file; it is renamed to ``path`` only when complete.

    option: the command-line option that named the path, for the error message.
    """
    path = os.fspath(path)
    where = f"{option} {path}" if option else path
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise OutputError(f"cannot write {where}: the directory {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.",
                                   suffix=".tmp" + os.path.splitext(path)[1], dir=folder)
    except OSError as e:
        raise _os_error(where, e) from None
    try:
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        writer(tmp)
        os.replace(tmp, path)
    except OSError as e:
        raise _os_error(where, e) from None
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)
    return path


def check_output_file(path, option: str) -> None:
    """Before the work: can ``path`` be written? InvalidInputError naming the option if its
    directory is missing or not writable, or the path is a directory."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InvalidInputError(f"{option} {path}: the directory {folder} does not exist")
    if os.path.isdir(path):
        raise InvalidInputError(f"{option} {path}: is a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{option} {path}: cannot write in {folder} (permission "
                                "denied)")


def check_output_dir(out_dir, option: str = "--out") -> None:
    """Before the work: can a set be written to ``out_dir``? InvalidInputError naming the
    option if not (not a directory, the working directory or one holding it, a parent that
    cannot be written)."""
    out_dir = os.fspath(out_dir)
    real = os.path.realpath(out_dir)
    if os.path.lexists(out_dir) and not os.path.isdir(out_dir):
        raise InvalidInputError(f"{option} {out_dir}: exists and is not a directory")
    cwd = os.path.realpath(os.getcwd())
    if cwd == real or cwd.startswith(real.rstrip(os.sep) + os.sep):
        raise InvalidInputError(
            f"{option} {out_dir}: is the working directory or holds it; rodplan replaces its "
            "output directory as a whole, so give it one of its own (e.g. out/NAME)")
    parent = os.path.dirname(real)
    while not os.path.isdir(parent):
        parent = os.path.dirname(parent)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{option} {out_dir}: cannot write in {parent} (permission "
                                "denied)")
    if os.path.isdir(real) and not os.access(real, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{option} {out_dir}: the directory is not writable")


def file_sha256(path: str) -> str:
    """The SHA-256 of a file's bytes, as hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_manifest(out_dir: str) -> dict[str, str]:
    """{name: sha256} of the files rodplan wrote in out_dir ({} if none or unreadable)."""
    try:
        with open(os.path.join(out_dir, MANIFEST), encoding="utf-8") as fh:
            m = json.load(fh)
    except (OSError, ValueError):
        return {}
    files = m.get("files") if isinstance(m, dict) else None
    if not isinstance(files, dict):
        return {}
    return {k: v for k, v in files.items() if isinstance(k, str) and isinstance(v, str)}


def _written_by_rodplan(path: str, manifest: dict[str, str]) -> bool:
    name = os.path.basename(path)
    return (name in manifest and os.path.isfile(path) and not os.path.islink(path)
            and file_sha256(path) == manifest[name])


try:
    _libc = ctypes.CDLL(None, use_errno=True)
except OSError:  # no C library to open by that name (not Linux): the two renames
    _libc = None
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: str, b: str) -> None:
    """Swap the directory entries a and b in one step (Linux renameat2)."""
    fn = getattr(_libc, "renameat2", None)
    if fn is None:
        raise OSError(errno.ENOSYS, "renameat2 is not available")
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) != 0:
        e = ctypes.get_errno()
        raise OSError(e, os.strerror(e), a)


def _swap(new: str, real: str) -> str | None:
    """Put directory ``new`` at ``real``; returns where the old directory is now (or None
    if there was none). Called with signals held."""
    if not os.path.isdir(real):
        try:
            os.rename(new, real)
            return None
        except OSError as e:
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise  # real appeared meanwhile (another run): exchange with it below
    try:
        _exchange(new, real)
        return new
    except OSError as e:
        if e.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
            raise
    old = tempfile.mktemp(prefix=os.path.basename(new) + ".old-", dir=os.path.dirname(new))
    os.rename(real, old)
    os.rename(new, real)
    return old


def write_set(out_dir, writers: dict[str, Writer], drop: tuple[str, ...] = (),
              option: str = "--out") -> list[str]:
    """Write files name -> writer(path) as one set into out_dir (module docstring); remove
    the names in ``drop`` if rodplan wrote them. Returns the paths written."""
    out_dir = os.fspath(out_dir)
    real = os.path.realpath(out_dir)
    parent, base = os.path.split(real)
    where = f"{option} {out_dir}"
    if os.path.lexists(real) and not os.path.isdir(real):
        raise InvalidInputError(f"{where}: exists and is not a directory")
    try:
        os.makedirs(parent, exist_ok=True)
        new = tempfile.mkdtemp(prefix=f".{base}.rodplan-", dir=parent)
    except OSError as e:
        raise _os_error(where, e) from None
    swapped = False
    try:
        manifest = {}
        for name, write in writers.items():
            path = os.path.join(new, name)
            write(path)
            manifest[name] = file_sha256(path)
        old_manifest = read_manifest(real) if os.path.isdir(real) else {}
        later = _carry_over(real, new, set(writers), drop, old_manifest, manifest)
        with open(os.path.join(new, MANIFEST), "w", encoding="utf-8") as fh:
            json.dump({"files": manifest}, fh, indent=1, sort_keys=True)
        mode = (stat.S_IMODE(os.stat(real).st_mode) if os.path.isdir(real)
                else 0o777 & ~_umask())
        os.chmod(new, mode)
        with _signals_held():
            old = _swap(new, real)
            swapped = True
            if old is not None:
                for name in later:  # subdirectories and the like: moved, never copied
                    with contextlib.suppress(FileNotFoundError):
                        os.rename(os.path.join(old, name), os.path.join(real, name))
                _clear_old(old, real, set(writers) | set(drop) | {MANIFEST}, later)
    except OSError as e:
        raise _os_error(where, e) from None
    finally:
        if not swapped:
            shutil.rmtree(new, ignore_errors=True)
    return [os.path.join(out_dir, n) for n in writers]


def _carry_over(real: str, new: str, names: set[str], drop: tuple[str, ...],
                old_manifest: dict[str, str], manifest: dict[str, str]) -> list[str]:
    """Link (or copy) into ``new`` every file of ``real`` that is not replaced or dropped;
    returns the other entries (directories, ...) to move after the swap."""
    if not os.path.isdir(real):
        return []
    later = []
    for name in sorted(os.listdir(real)):
        src = os.path.join(real, name)
        if name in names or name == MANIFEST:
            continue
        if name in drop and _written_by_rodplan(src, old_manifest):
            continue
        if os.path.isdir(src) and not os.path.islink(src):
            later.append(name)
            continue
        dst = os.path.join(new, name)
        try:
            os.link(src, dst, follow_symlinks=False)
        except FileNotFoundError:
            continue  # gone meanwhile
        except OSError:
            if os.path.islink(src) or not os.path.isfile(src):
                later.append(name)
                continue
            shutil.copy2(src, dst)
        if name in old_manifest:  # still rodplan's (e.g. a storyboard of `rodplan show`)
            manifest[name] = old_manifest[name]
    return later


def _clear_old(old: str, real: str, ours: set[str], moved: list[str]) -> None:
    """Empty and remove the swapped-out directory: the old files of the set, and the files
    now also (linked or copied) in ``real``. Anything else stays where it is."""
    for name in os.listdir(old):
        p = os.path.join(old, name)
        q = os.path.join(real, name)
        if os.path.isdir(p) and not os.path.islink(p):
            continue
        if name in ours or os.path.lexists(q):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p)
    with contextlib.suppress(OSError):
        os.rmdir(old)
