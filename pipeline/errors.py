"""The one error type a user ever sees.

Every mistake in a user's input (a malformed file, a missing column, an impossible
parameter) raises :class:`UnloaderError`. The CLI catches it and prints its one-line
message, ``FILE:LINE:COLUMN: what is wrong``, and exits with status 2; any other
exception is a bug in the package and keeps its traceback.
"""

from __future__ import annotations

from os import PathLike


class UnloaderError(Exception):
    """A user-facing error: names the file, optionally the line and column, and the problem.

    Example
    -------
    >>> str(UnloaderError("time is not strictly increasing", file="walk.mot", line=12))
    'walk.mot:12: time is not strictly increasing'
    """

    def __init__(
        self,
        message: str,
        *,
        file: str | PathLike | None = None,
        line: int | None = None,
        column: int | str | None = None,
    ):
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        self.column = column
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = []
        if self.file is not None:
            where.append(self.file)
        if self.line is not None:
            where.append(str(self.line))
        if self.column is not None:
            where.append(f"column {self.column}" if isinstance(self.column, str) else str(self.column))
        text = " ".join(self.message.split())  # one line, whatever the message held
        return ":".join(where) + (": " if where else "") + text


# The largest input file read (bytes), stated so that /dev/zero-like or runaway files are
# refused before reading. A 10-minute full-body trial at 2 kHz is ~250 MB of text; a model
# or setup file is a few MB.
MAX_INPUT_BYTES = 512 * 1024 * 1024
MAX_TEXT_CONFIG_BYTES = 16 * 1024 * 1024  # TOML configs, manifests, subject.toml, sidecars


def _kind_of_special(mode: int) -> str:
    import stat

    for test, name in ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_input_file(path: str | PathLike, kind: str, limit: int = MAX_INPUT_BYTES) -> int:
    """Refuse, before reading, anything but a regular file of at most ``limit`` bytes; returns its size.

    A FIFO would block the reader forever and a device such as /dev/zero never ends: both
    are refused by their type, without opening them.

    Example
    -------
    >>> check_input_file("/dev/zero", "a storage file")
    Traceback (most recent call last):
    ...
    pipeline.errors.UnloaderError: /dev/zero: is a character device, not a storage file
    """
    import os
    import stat

    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise UnloaderError("file not found", file=path) from None
    except (OSError, ValueError) as exc:  # ENAMETOOLONG, ELOOP, EACCES on a folder, NUL byte
        raise UnloaderError(f"cannot read the file: {getattr(exc, 'strerror', None) or exc}", file=path) from None
    if stat.S_ISDIR(info.st_mode):
        raise UnloaderError(f"is a directory, not {kind}", file=path)
    if not stat.S_ISREG(info.st_mode):
        raise UnloaderError(f"is {_kind_of_special(info.st_mode)}, not {kind}", file=path)
    if info.st_size > limit:
        raise UnloaderError(
            f"is {info.st_size / 2**20:.0f} MiB, larger than the {limit / 2**20:.0f} MiB accepted for {kind}", file=path
        )
    return info.st_size


def read_input_bytes(path: str | PathLike, kind: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a user's input file; a missing, directory, special or too large file is an UnloaderError.

    ``kind`` names what the file should be, for the message ("an XML file", "a storage file").
    The file is opened non-blocking and checked again once open (it cannot be swapped for a
    FIFO between the check and the read), and at most ``limit`` bytes are read.

    Example
    -------
    >>> read_input_bytes("/no/such/walk.mot", "a storage file")
    Traceback (most recent call last):
    ...
    pipeline.errors.UnloaderError: /no/such/walk.mot: file not found
    """
    import os
    import stat

    check_input_file(path, kind, limit)
    try:
        handle = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise UnloaderError("file not found", file=path) from None
    except IsADirectoryError:
        raise UnloaderError(f"is a directory, not {kind}", file=path) from None
    except OSError as exc:
        raise UnloaderError(f"cannot read the file: {exc.strerror}", file=path) from None
    try:
        info = os.fstat(handle)
        if not stat.S_ISREG(info.st_mode):
            raise UnloaderError(f"is {_kind_of_special(info.st_mode)}, not {kind}", file=path)
        if info.st_size > limit:
            raise UnloaderError(f"is larger than the {limit / 2**20:.0f} MiB accepted for {kind}", file=path)
        # the size the open file has, in one read (no joining of chunks); then whatever it grew by
        first = os.read(handle, info.st_size + 1) if info.st_size else b""
        more = os.read(handle, 1 << 20) if first else b""
        if first and not more:
            return first
        chunks, total = [first, more], len(first) + len(more)
        if total > limit:
            raise UnloaderError(f"is larger than the {limit / 2**20:.0f} MiB accepted for {kind}", file=path)
        while True:
            chunk = os.read(handle, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise UnloaderError(f"is larger than the {limit / 2**20:.0f} MiB accepted for {kind}", file=path)
        return b"".join(chunks)
    except OSError as exc:
        raise UnloaderError(f"cannot read the file: {exc.strerror}", file=path) from None
    finally:
        os.close(handle)
