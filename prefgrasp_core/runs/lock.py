"""One writer per run: an exclusive ``flock`` on a lock file inside the directory written to.

``prefgrasp run`` and ``prefgrasp resume`` hold ``run.lock`` in the experiment directory for as long as they run;
every trial (in this process or in a worker of the local process pool) holds ``trial.lock`` in its trial directory.
The two names differ because a run with one trial writes its trial files into the experiment directory, and two
``flock`` calls of one process on two descriptors of the same file exclude each other.

Why ``flock`` and not a "does the file exist" test: the kernel drops the lock when its holder dies, however it dies
(kill -9 included), so a stale lock never needs cleaning up, and the test and the taking of the lock are one atomic
step — two runs started together cannot both see a free directory. The lock file is never deleted (deleting it
would let a second process lock a new file of the same name while the first still holds the old one); it holds the
holder's PID and command for the error message of the one refused.
"""

from __future__ import annotations

import errno
import fcntl
import os
import sys
from pathlib import Path
from types import TracebackType

from ..errors import RunLocked

__all__ = ["DirectoryLock", "RUN_LOCK", "TRIAL_LOCK", "lock_holder", "is_locked", "refuse_if_locked"]

RUN_LOCK = "run.lock"
TRIAL_LOCK = "trial.lock"


class DirectoryLock:
    """``with DirectoryLock(directory, RUN_LOCK, what="run"):`` — refused at once with :class:`RunLocked` (naming
    the holder's PID) while another process holds it."""

    def __init__(self, directory: str | Path, name: str = RUN_LOCK, what: str = "run"):
        self.path = Path(directory) / name
        self.what = what
        self._fd: int | None = None

    def acquire(self) -> DirectoryLock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise _locked(self.path, self.what) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {' '.join(sys.argv[:3])}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)  # closing the descriptor drops the lock

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> DirectoryLock:
        return self.acquire()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.release()


def lock_holder(path: str | Path) -> str | None:
    """ "process PID (command)" of a lock file's last holder as it wrote itself down, or None if unreadable."""
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    pid, _, command = text.partition(" ")
    if not pid.isdigit():
        return None
    return f"process {pid}" + (f" ({command})" if command else "")


def is_locked(directory: str | Path, name: str = RUN_LOCK) -> bool:
    """Whether a live process holds ``name`` in ``directory`` (tested by trying to take it, then letting go)."""
    path = Path(directory) / name
    if not path.exists():
        return False
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def refuse_if_locked(directory: str | Path, name: str = RUN_LOCK, what: str = "run") -> None:
    """Raise :class:`RunLocked` at once if a live process holds ``name`` in ``directory`` (creates nothing).

    A fast path for ``prefgrasp resume`` before the heavy imports; the lock itself is taken later, atomically."""
    if is_locked(directory, name):
        raise _locked(Path(directory) / name, what)


def _locked(path: Path, what: str) -> RunLocked:
    holder = lock_holder(path) or "another process"
    directory = path.parent
    return RunLocked(
        f"{directory} is in use: {holder} is writing this {what}; wait for it to finish "
        f"(`prefgrasp status {directory}`), or stop it and then `prefgrasp resume {directory}`"
    )
