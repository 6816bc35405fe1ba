"""Writing output files atomically, with the permissions a user expects.

Every output is written to a temporary file in its own directory and renamed into place
only when complete (``os.replace`` is atomic on POSIX): an interrupted run never leaves a
truncated file and never destroys an earlier good one. Temporary files are created
owner-only (0600) by :mod:`tempfile`; :func:`publish` gives the finished file the mode an
ordinary ``open()`` would (0666 less the umask) so colleagues and cluster workers can read it
(:func:`atomic_write_bytes` creates its temporary file with that mode directly).

The file-name policy: a name taken from an input's content (a model's name in its .osim, a
trial or subject name, an ID setup's output name) becomes one plain path component
(:func:`safe_component`); every write lands inside the output directory
(:func:`inside_output`); writing never replaces a non-regular file such as a device node or
a FIFO (:func:`check_replaceable`). A trial's result set is written to a staging directory
inside the output directory and moved into place whole (:func:`publish_set`).
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
from pathlib import Path

from pipeline.errors import UnloaderError

STAGING_PREFIX = ".unloader-staging-"
MAX_NAME_CHARS = 120  # file systems allow 255 bytes; leave room for suffixes


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary_beside(path: str | Path, suffix: str = ".partial") -> Path:
    """A new empty temporary file in ``path``'s directory (created if needed)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(handle)
    return Path(name)


def safe_component(name: str, what: str = "name") -> str:
    """``name`` (from an input file's content) as one plain file-name component.

    Path separators and ``.``/``..`` parts are dropped (the parts that remain are joined
    with ``_``), characters other than letters, digits, ``._-+`` become ``_``, leading dots
    are removed (no hidden files) and the result is at most MAX_NAME_CHARS long.

    Example
    -------
    >>> safe_component("../../../../x"), safe_component("/abs/model"), safe_component("walk 1")
    ('x', 'abs_model', 'walk_1')
    """
    parts = [part for part in re.split(r"[/\\]+", str(name)) if part not in ("", ".", "..")]
    text = re.sub(r"[^\w.+-]", "_", "_".join(parts), flags=re.ASCII).lstrip(".")[:MAX_NAME_CHARS]
    if not text.strip("_"):
        raise UnloaderError(f"{what} {name!r} gives no usable file name")
    return text


def inside_output(out_dir: str | Path, path: str | Path) -> Path:
    """``path`` if it lies inside ``out_dir`` (after resolving ``..`` and links), else an UnloaderError."""
    root, target = Path(out_dir).resolve(), Path(path).resolve()
    if target != root and root not in target.parents:
        raise UnloaderError(f"refusing to write outside the output directory {root}", file=path)
    return Path(path)


def check_replaceable(path: str | Path) -> None:
    """UnloaderError if ``path`` exists and is not a regular file (or a link): never replace a device or FIFO."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise UnloaderError(f"cannot write here: {exc.strerror}", file=path) from None
    if stat.S_ISDIR(mode):
        raise UnloaderError("is a directory; refusing to replace it with a file", file=path)
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        raise UnloaderError("is not a regular file (a device, FIFO or socket); refusing to replace it", file=path)


def publish(temporary: str | Path, path: str | Path) -> Path:
    """Give ``temporary`` ordinary permissions and rename it to ``path`` atomically."""
    check_replaceable(path)
    os.chmod(temporary, 0o666 & ~_umask())
    os.replace(temporary, path)
    return Path(path)


def atomic_write_bytes(path: str | Path, data) -> Path:
    """Write ``data`` (bytes, or a list of bytes-like pieces written one after the other, e.g. a header and
    numpy text blocks, without joining them first) to ``path`` atomically.

    The temporary file is created beside ``path`` with an ordinary ``open()``'s mode (0666, the kernel
    applies the umask: no ``chmod`` afterwards), written through its descriptor and renamed over
    ``path`` once complete (:func:`publish`'s checks: never over a directory, device or FIFO).

    Example
    -------
    >>> import tempfile, os, stat
    >>> p = atomic_write_bytes(os.path.join(tempfile.mkdtemp(), "a.txt"), b"hi")
    >>> p.read_bytes(), oct(stat.S_IMODE(p.stat().st_mode)) == oct(0o666 & ~_umask())
    (b'hi', True)
    >>> atomic_write_bytes(p, [b"h", memoryview(b"o")]).read_bytes()
    b'ho'
    """
    path = Path(path)
    handle, temporary = _open_beside(path)
    try:
        try:
            write_pieces(handle, [data] if isinstance(data, (bytes, bytearray, memoryview)) else data)
        finally:
            os.close(handle)
        check_replaceable(path)
        os.replace(temporary, path)
        return path
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise


def write_pieces(handle: int, pieces) -> None:
    """Write every bytes-like piece of ``pieces`` to the open descriptor ``handle``, in order and whole."""
    for piece in pieces:
        view = memoryview(piece).cast("B")
        while view:
            view = view[os.write(handle, view):]


_NEW_FILE = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)


def _open_beside(path: Path, suffix: str = ".partial") -> tuple[int, str]:
    """(descriptor, name) of a new file open for writing in ``path``'s directory (created if needed),
    named ``.<name>.<random>.partial`` like :func:`temporary_beside`'s, mode 0666 less the umask."""
    directory = str(path.parent)
    for _ in range(100):
        name = os.path.join(directory, f".{path.name}.{os.urandom(6).hex()}{suffix}")
        try:
            return os.open(name, _NEW_FILE, 0o666), name
        except FileExistsError:
            continue
        except FileNotFoundError:  # the directory: made once, then the name tried again
            path.parent.mkdir(parents=True, exist_ok=True)
    raise FileExistsError(f"no unused temporary name beside {path}")


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def check_writable_dir(out_dir: str | Path) -> Path:
    """Create ``out_dir`` if needed and prove a file can be created in it, before any computing.

    A read-only folder, a file in the way or a full disk's refusal becomes one UnloaderError.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UnloaderError("exists and is not a directory (give an output directory)", file=out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(prefix=".unloader-write-test.", dir=out_dir)
        os.close(handle)
        os.unlink(name)
    except OSError as exc:
        raise UnloaderError(f"cannot write to the output directory: {exc.strerror or exc}", file=out_dir) from None
    return out_dir


def new_staging_dir(out_dir: str | Path) -> Path:
    """A fresh staging directory inside ``out_dir`` (same file system: moves out of it are renames)."""
    return Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out_dir))


def remove_stale_staging(out_dir: str | Path) -> list[Path]:
    """Delete staging directories an interrupted run left in ``out_dir`` (call holding the output lock)."""
    stale = [p for p in Path(out_dir).glob(f"{STAGING_PREFIX}*") if p.is_dir() and not p.is_symlink()]
    for path in stale:
        shutil.rmtree(path, ignore_errors=True)
    return stale


def publish_set(staged: dict[Path, Path], replaced: list[Path], backup_dir: Path) -> None:
    """Move every staged file or folder onto its destination, all or none.

    ``staged`` maps a staged path to its final path; ``replaced`` lists earlier outputs of the
    same set to take away (the new set replaces the old whole, nothing old stays mixed in).
    The old files are first moved to ``backup_dir``; if any move fails, what was moved is put
    back and the error re-raised, so the previous set stays intact. All moves are renames
    within one file system: they need no space.
    """
    for final in staged.values():
        check_replaceable(final) if not Path(final).is_dir() else None
    backup_dir.mkdir(parents=True, exist_ok=True)
    old = [p for p in dict.fromkeys([*replaced, *staged.values()]) if os.path.lexists(p)]
    moved_old: list[tuple[Path, Path]] = []
    moved_new: list[tuple[Path, Path]] = []
    try:
        for index, path in enumerate(old):
            keep = backup_dir / f"{index}-{Path(path).name}"
            os.rename(path, keep)
            moved_old.append((path, keep))
        for source, final in staged.items():
            Path(final).parent.mkdir(parents=True, exist_ok=True)
            os.rename(source, final)
            moved_new.append((source, final))
    except BaseException:
        for source, final in reversed(moved_new):
            os.rename(final, source)
        for path, keep in reversed(moved_old):
            os.rename(keep, path)
        raise
    shutil.rmtree(backup_dir, ignore_errors=True)


def remembered_per_file_version(path: str | os.PathLike, store: dict, limit: int, compute, settled_s: float):
    """``compute(path)``, remembered in ``store`` (at most ``limit`` entries, the oldest dropped) by
    the file's path, device, inode, size and modification and change times (ns), but only once the
    file is older than ``settled_s`` seconds, so that a rewrite within the file system's time
    resolution cannot go unnoticed (git's "racy" rule). ``compute``'s result is kept as it is:
    return something immutable."""
    import time

    status = os.stat(path)
    key = (os.path.abspath(path), status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns, status.st_ctime_ns)
    if key in store:
        return store[key]
    value = compute(path)
    if time.time_ns() - max(status.st_mtime_ns, status.st_ctime_ns) > settled_s * 1e9:
        if len(store) >= limit:
            store.pop(next(iter(store)))
        store[key] = value
    return value
