"""The compiled law's disk cache: numba's, in a folder rnc makes private and checks.

numba unpickles its cache files, so whoever can write them runs code in every later
process that loads them. The cache of :mod:`._compiled` therefore lives in a folder of the
user's (``NUMBA_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/rnc/numba``, by default
``~/.cache/rnc/numba``), created mode 0700 level by level, its files written 0600; before
anything is read from it, the folder, its files and the folders above it are checked
(:func:`untrusted`), and a cache someone else could have written is refused
(:class:`UntrustedCacheError`: the law then runs on numpy). A file that does not load (cut
short, damaged) is deleted, said once on stderr, and compiled again. :func:`on_miss` is
called when an entry point is about to compile, not load: the compile notice, or
:class:`Deferred` when the compiling is left to a background process
(:func:`compile_in_background`, which the ``rnc`` command asks for: its first run is not
held up by the compiler).

Private; imported by :mod:`._compiled` only (it needs numba).
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import pickle
import stat
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import numba
from numba.core import caching


class UntrustedCacheError(RuntimeError):
    """The cache folder, or a file in it, could have been written by someone else."""


class Deferred(Exception):
    """An entry point not cached yet, whose compiling is left to a background process."""


def nothing() -> None:
    """The default :data:`on_miss`."""


#: Called with no argument when an entry point is about to compile (a cache miss).
on_miss: Callable[[], None] = nothing
#: Files found damaged and removed in this process (each said once).
REMOVED: set[str] = set()


def cache_root() -> Path:
    """The folder the compiled law is cached under: ``NUMBA_CACHE_DIR``, else the user's."""
    given = getattr(numba.config, "CACHE_DIR", "")  # NUMBA_CACHE_DIR, read by numba
    if given:
        return Path(given).absolute()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base).absolute() / "rnc" / "numba"


def _say(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # a closed stderr: the notice is not worth an error
        pass


def _problem(path: Path, info: os.stat_result, *, above: bool = False) -> str | None:
    """Why ``path`` could have been written by someone else, or None.

    ``above``: a folder above the cache's root, which root may own and which may be
    writable by others when it is sticky (/tmp: nobody can move another's entries).
    """
    mine = os.geteuid() if hasattr(os, "geteuid") else info.st_uid
    if info.st_uid != mine and not (above and info.st_uid == 0):
        return f"{path} is owned by uid {info.st_uid}, not this user (uid {mine})"
    writable = info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    if writable and not (above and stat.S_ISDIR(info.st_mode)
                         and info.st_mode & stat.S_ISVTX):
        who = "group and others" if writable == stat.S_IWGRP | stat.S_IWOTH else (
            "its group" if writable == stat.S_IWGRP else "others")
        return f"{path} is writable by {who} (mode {stat.S_IMODE(info.st_mode):04o})"
    return None


def untrusted(folder: Path, root: Path) -> str | None:
    """Why the cache ``folder`` (below ``root``) is not to be loaded from, or None.

    Refused: ``folder``, ``root`` and the folders between not this user's or writable by
    group or others; a file in ``folder`` that is a symbolic link, not this user's or
    writable by group or others; a folder above ``root`` not this user's or root's, or
    writable by others without the sticky bit.
    """
    try:
        for entry in os.scandir(folder):
            info = entry.stat(follow_symlinks=False)
            if stat.S_ISLNK(info.st_mode):
                return f"{entry.path} is a symbolic link"
            problem = _problem(Path(entry.path), info)
            if problem:
                return problem
        level = folder
        while True:
            inside = level == root or root in level.parents
            problem = _problem(level, os.stat(level), above=not inside)
            if problem or level.parent == level:
                return problem
            level = level.parent
    except FileNotFoundError:
        return None  # nothing there yet: nothing to load
    except OSError as error:
        return f"{error.filename} cannot be checked ({error.strerror})"


def make_private(folder: Path) -> None:
    """Create ``folder`` and the missing folders above it (``~/.cache`` too), each mode 0700.

    Raises:
        OSError: a folder cannot be created.
    """
    missing = []
    level = folder
    while not level.exists() and level.parent != level:
        missing.append(level)
        level = level.parent
    for level in reversed(missing):
        with contextlib.suppress(FileExistsError):  # another process made it meanwhile
            os.mkdir(level, 0o700)


def _read(path: str) -> bytes:
    """A cache file's bytes, once its owner and mode say only this user wrote it.

    Raises:
        FileNotFoundError: no such file.
        UntrustedCacheError: it is a link, or someone else could have written it.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise UntrustedCacheError(f"{path} is a symbolic link") from error
        raise
    with os.fdopen(fd, "rb") as handle:
        problem = _problem(Path(path), os.fstat(handle.fileno()))
        if problem:
            raise UntrustedCacheError(problem)
        return handle.read()


def _damaged(path: str, error: BaseException) -> None:
    """Delete a cache file that does not load, and say so once."""
    with contextlib.suppress(OSError):
        os.unlink(path)
    if path not in REMOVED:
        REMOVED.add(path)
        text = " ".join(str(error).split())[:120]
        _say(f"rnc: removed a damaged cache file of the compiled neural law, {path} "
             f"({type(error).__name__}: {text}); compiling it again (about a minute, once)")


class _CacheFile(caching.IndexDataCacheFile):
    """numba's index and data files, read only when trusted, written 0600."""

    def _load_index(self) -> dict[Any, Any]:
        try:
            data = _read(self._index_path)
        except FileNotFoundError:
            return {}
        try:
            stream = io.BytesIO(data)
            if pickle.load(stream) != self._version:
                return {}  # another numba's: its stream is not read
            stamp, overloads = pickle.loads(stream.read())
        except Exception as error:
            _damaged(self._index_path, error)
            return {}
        return overloads if stamp == self._source_stamp else {}

    def _load_data(self, name: str) -> Any:
        path = self._data_path(name)
        data = _read(path)  # FileNotFoundError: numba's load() returns None
        try:
            return pickle.loads(data)
        except Exception as error:
            _damaged(path, error)
            return None

    def discard(self, key: Any, error: BaseException) -> None:
        """Delete the data file of ``key``, which unpickled but did not load."""
        name = self._load_index().get(key)
        if name is not None:
            _damaged(self._data_path(name), error)

    @contextlib.contextmanager
    def _open_for_write(self, filepath: str) -> Iterator[IO[bytes]]:
        temporary = f"{filepath}.tmp.{uuid.uuid4().hex[:16]}"
        fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL
                     | getattr(os, "O_NOFOLLOW", 0), 0o600)
        try:
            with os.fdopen(fd, "wb") as handle:
                yield handle
            os.replace(temporary, filepath)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
            raise


class _Locator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """The cache folder: :func:`cache_root`, then numba's per-source-folder subfolder."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self.root = cache_root()
        self.folder = self.root / self.get_suitable_cache_subpath(py_file)

    def get_cache_path(self) -> str:
        return str(self.folder)

    def ensure_cache_path(self) -> None:
        make_private(self.folder)
        tempfile.TemporaryFile(dir=self.folder).close()  # writable, as numba checks


class _Impl(caching.CompileResultCacheImpl):
    _locator_classes = [_Locator]  # noqa: RUF012 (numba's class attribute)


class TrustedCache(caching.FunctionCache):
    """numba's function cache in :func:`cache_root`, checked before every load."""

    _impl_class = _Impl

    def __init__(self, py_func: Any) -> None:
        super().__init__(py_func)
        if not isinstance(self._impl.locator, _Locator):  # NUMBA_CACHE_LOCATOR_CLASSES
            raise RuntimeError("numba's cache locators were overridden; rnc caches the "
                               "law only where it can check the folder")
        self._trusted = _CacheFile(self._cache_path, self._impl.filename_base,
                                   self._impl.locator.get_source_stamp())
        self._cache_file = self._trusted  # what numba's own methods read and write

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        locator = self._impl.locator
        problem = untrusted(locator.folder, locator.root)
        if problem:
            raise UntrustedCacheError(
                f"not loading the compiled neural law from its cache: {problem} (remove "
                f"{locator.folder}, or set NUMBA_CACHE_DIR to a folder of your own)")
        loaded = super().load_overload(sig, target_context)
        if loaded is None:
            on_miss()
        return loaded

    def _load_overload(self, sig: Any, target_context: Any) -> Any:
        if not self._enabled:
            return None
        key = self._index_key(sig, target_context.codegen())
        data = self._trusted.load(key)
        if data is None:
            return None
        try:
            return self._impl.rebuild(target_context, data)
        except Exception as error:  # unpickled, but not a compiled result this numba loads
            self._trusted.discard(key, error)
            return None


class NoCache(caching.NullCache):
    """No disk cache (none could be made): every process compiles, and says so."""

    def load_overload(self, sig: Any, target_context: Any) -> None:
        on_miss()


#: The background compile's lock (holding its process id) and its log, in the cache root.
LOCK_NAME = "compiling.lock"
LOG_NAME = "compile.log"
#: A lock older than this is stale whatever its process id says (reused ids) [s]: a
#: compile takes about a minute on an idle machine, minutes on a loaded one.
STALE_LOCK_SECONDS = 1800.0


def _running(lock: Path) -> int | None:
    """The process id of the background compile that holds ``lock``, or None (stale).

    A lock that is not this user's regular file, is older than
    :data:`STALE_LOCK_SECONDS`, names no process or a process that has ended is stale.
    """
    try:
        info = os.lstat(lock)
        if (not stat.S_ISREG(info.st_mode) or _problem(lock, info) is not None
                or time.time() - info.st_mtime > STALE_LOCK_SECONDS):
            return None
        pid = int(_read(str(lock)).decode("ascii").strip() or "0")
        if pid <= 0:
            return None
        os.kill(pid, 0)
    except (OSError, ValueError, UntrustedCacheError):
        # No such process (ProcessLookupError is an OSError), no such file, garbage.
        return None
    return pid


def compile_in_background(command: list[str], cwd: Path, env: dict[str, str]) -> str:
    """Start ``command`` (it compiles and caches the law) unless one is running; what to say.

    The command waits for the caller to end first (:func:`wait_for`).

    The process is detached (its own session: a Ctrl-C or a hang-up of the terminal does
    not reach it, and it may outlive the command that started it, which is the point),
    writes to :data:`LOG_NAME` in the cache root, and removes :data:`LOCK_NAME` when it
    ends (:func:`release`); a second command meanwhile finds the lock and starts none.

    Args:
        command: the program and its arguments.
        cwd: its working folder.
        env: its environment.

    Returns:
        The notice: compiling started, or already running, in the background.

    Raises:
        OSError: the cache root cannot be made, or the process cannot be started.
    """
    root = cache_root()
    make_private(root)
    lock, log = root / LOCK_NAME, root / LOG_NAME
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    for _attempt in range(2):
        try:
            fd = os.open(lock, flags, 0o600)
            break
        except FileExistsError:
            pid = _running(lock)
            if pid is not None:
                return (f"numba's background compile of it is under way (process {pid}, "
                        f"log {log})")
            with contextlib.suppress(OSError):  # stale: another process may remove it too
                os.unlink(lock)
    else:
        return f"another process is starting its compiling in the background ({lock})"
    with os.fdopen(fd, "w") as handle:
        try:
            out = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC
                          | getattr(os, "O_NOFOLLOW", 0), 0o600)
            try:
                process = subprocess.Popen(
                    command, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=out,
                    stderr=subprocess.STDOUT, close_fds=True, start_new_session=True)
            finally:
                os.close(out)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(lock)
            raise
        handle.write(f"{process.pid}\n")
    return (f"numba compiles it in the background once this command ends, for the next "
            f"runs (once per machine, about a minute on an idle machine; process "
            f"{process.pid}, log {log})")


#: The longest a background compile waits for the command that started it [s]: past
#: this, it compiles anyway (the command's process id may have been reused).
MAX_WAIT_SECONDS = 12 * 3600.0


def wait_for(pid: int, poll: float = 0.5, most: float = MAX_WAIT_SECONDS) -> None:
    """Return once process ``pid`` has ended (or after ``most`` [s]), keeping the lock fresh.

    The background compile starts when the command that needed it ends, so that it does
    not take the cores of that command's runs (even at the lowest priority it slowed a
    first ``rnc paper`` on 2 shared cores, README: Performance). The lock's time is
    touched meanwhile, so that a long command does not make it look stale.
    """
    lock = cache_root() / LOCK_NAME
    start = time.monotonic()
    while time.monotonic() - start < most:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        except PermissionError:  # another user's process: the id was reused
            return
        with contextlib.suppress(OSError):
            os.utime(lock)
        time.sleep(poll)


def release() -> None:
    """Remove the background compile's lock if this process holds it (at its end)."""
    lock = cache_root() / LOCK_NAME
    with contextlib.suppress(OSError, ValueError, UntrustedCacheError):
        if int(_read(str(lock)).decode("ascii").strip()) == os.getpid():
            os.unlink(lock)
