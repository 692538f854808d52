"""One compile cache for the C the toolbox generates (verification runs, the legs' dynamics).

:func:`compiled_library` turns generated C into a loaded ``ctypes.CDLL`` (:class:`CompiledLibrary`): it compiles once per
name, compiler and flags (and, for ``-march=native`` code, CPU), keeps the shared library on disk, and on later calls loads it again
only after checking it against the SHA-256 recorded when it was compiled.

Why a library here can be trusted
---------------------------------
A cached library's name is a hash anyone can compute, and loading a library runs its
constructors, so a file someone else could put in the cache is code they run as you. The rules:

* **The directory is private.** ``$COMPLIANTCTL_CACHE`` if set, else
  ``$XDG_CACHE_HOME/compliantctl`` (default ``~/.cache/compliantctl``). It is created mode 0700;
  on every call it must be a directory owned by you and not writable by group or others, and
  every directory above it must belong to you or root and not be writable by others unless it
  has the sticky bit (``/tmp``) -- else nobody but you can add, replace or rename entries.
* **The digest record is trusted because the directory is.** Compiling writes the library into
  a private build directory inside the cache, hashes it, renames it into place as
  ``<name>.<digest16>.so`` and then writes ``<name>.sha256`` (atomically). A planted library
  would need a planted record beside it, which needs write access to the private directory, that
  is, your own account. A library without a record is never loaded.
* **The bytes checked are the bytes loaded.** The library is read once through a descriptor
  opened without following links, hashed, and the same bytes are written to a fresh ``mkstemp``
  file in the cache, which is ``dlopen``-ed and unlinked at once: no window between check and
  load, and a cache file truncated while a process runs cannot break that process's mapping.
* **A mismatch is repaired, not loaded.** A truncated, garbage or replaced library (or record)
  is reported once as a :class:`CompileCacheWarning`, deleted and compiled again.
* **No silent fallback to a shared place.** An explicitly set ``$COMPLIANTCTL_CACHE`` that is
  unsafe or cannot be created raises :class:`~compliantctl.errors.CompileCacheError` naming the
  directory. If the default directory cannot be used, a private ``tempfile.mkdtemp`` directory
  (0700, removed at exit) serves the process, with a warning saying so. Callers that can run
  without C (the verification's CasADi VM) fall back on :class:`~compliantctl.errors.CompileError`
  and say so.
* **An interrupted compile leaves nothing.** The compiler runs in its own process group; on
  ``KeyboardInterrupt``, timeout or any other exception the whole group is killed and the build
  directory removed. A build directory names the process that made it; one left by a process
  killed outright (SIGKILL, the OOM killer) is removed by the next compile into that cache.
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import hashlib
import os
import platform
import re
import shutil
import signal
import stat
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from .errors import CompileCacheError, CompileError, ParameterError

__all__ = ["CompileCacheWarning", "CompiledLibrary", "cache_directory", "c_compiler", "compiled_library",
           "source_digest", "file_digest",
           "library_paths"]

#: The environment variable naming the cache directory.
CACHE_VARIABLE = "COMPLIANTCTL_CACHE"

_NAME = re.compile(r"[A-Za-z0-9_]+")
_HEX_DIGEST = re.compile(r"[0-9a-f]{64}")
#: Libraries already loaded in this process, by SHA-256 (the same bytes are loaded once).
_LOADED: dict[str, ctypes.CDLL] = {}
_fallback: Path | None = None


class CompileCacheWarning(UserWarning):
    """The compile cache repaired a library or serves from a temporary directory."""


@dataclass(frozen=True)
class CompiledLibrary:
    """A library loaded from the cache.

    Attributes
    ----------
    handle : ctypes.CDLL
        The loaded library (``RTLD_LOCAL``), from bytes whose SHA-256 is ``sha256``.
    path : Path
        The cache file those bytes were read from (in the private cache directory).
    sha256 : str
        Hex SHA-256 recorded when it was compiled.
    """

    handle: ctypes.CDLL
    path: Path
    sha256: str


def source_digest(*modules: str) -> str:
    """Digest of the package modules that shape a generated library (part of its cache name).

    A library's name must change whenever the code that generates it does, or a cache would
    keep handing back a library built by older code.

    Parameters
    ----------
    *modules : str
        Paths relative to the package folder, e.g. ``"verify/engine/compiled_run.py"``.

    Returns
    -------
    str
        16 hex digits of the SHA-256 over the modules' bytes, in the given order.
    """
    package = Path(__file__).parent
    digest = hashlib.sha256()
    for name in modules:
        digest.update(name.encode() + b"\0" + (package / name).read_bytes())
    return digest.hexdigest()[:16]


def file_digest(path: str | os.PathLike) -> str:
    """SHA-256 of a file's bytes, read again only when its modification time or size changes.

    A file a generated library is keyed by (a URDF) is asked for at every run of a sweep;
    its size and modification time [ns] are looked up every time (one ``stat``), its bytes
    hashed once per (path, mtime, size) in the process.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    str
        64 lowercase hexadecimal digits.

    Raises
    ------
    OSError
        When the file cannot be read.
    """
    st = os.stat(path)
    return _file_digest(os.fspath(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def c_compiler() -> str | None:
    """The C compiler used for generated code: ``$CC`` (if on the PATH), else ``gcc``, else ``cc``.

    Returns
    -------
    str or None
        Absolute path of the compiler, or None when there is none.
    """
    return shutil.which(os.environ.get("CC") or "gcc") or shutil.which("gcc") or shutil.which("cc")


def cache_directory() -> Path:
    """The private directory compiled libraries are kept in, created and checked on every call.

    Returns
    -------
    Path
        ``$COMPLIANTCTL_CACHE`` when set; else ``$XDG_CACHE_HOME/compliantctl`` (default
        ``~/.cache/compliantctl``); else, with a :class:`CompileCacheWarning`, a private
        temporary directory for this process.

    Raises
    ------
    CompileCacheError
        ``$COMPLIANTCTL_CACHE`` is set but cannot be created, is not a directory, belongs to
        another user, or it or a directory above it is writable by others.
    """
    explicit = os.environ.get(CACHE_VARIABLE)
    if explicit:
        return _private_directory(Path(explicit).expanduser(), f"${CACHE_VARIABLE}")
    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
        return _private_directory(base / "compliantctl", "the default compile cache")
    except (CompileCacheError, RuntimeError) as exc:  # RuntimeError: no home directory
        return _fallback_directory(str(exc))


def library_paths(name: str, *, compiler: str, flags: Sequence[str] = ("-O2",),
                  link_flags: Sequence[str] = ()) -> tuple[Path, Path | None]:
    """Where :func:`compiled_library` records and keeps ``name`` (for inspection and tests).

    Parameters
    ----------
    name : str
        The library's cache key, as given to :func:`compiled_library`.
    compiler : str
        The C compiler (part of the key).
    flags, link_flags : sequence of str
        The compiler and link flags (part of the key).

    Returns
    -------
    (Path, Path or None)
        The digest record ``<stem>.sha256`` and the library it names (None without a valid record).
    """
    cache = cache_directory()
    stem = _stem(name, compiler, flags, link_flags)
    record = cache / f"{stem}.sha256"
    digest = _read_record(record)
    return record, (cache / f"{stem}.{digest[:16]}.so" if digest else None)


def compiled_library(name: str, write_source: Callable[[Path], Path], *, compiler: str | None = None,
                     flags: Sequence[str] = ("-O2",), link_flags: Sequence[str] = (),
                     timeout: float | None = None) -> CompiledLibrary:
    """Load the library ``name`` from the cache, compiling it first when it is absent or damaged.

    Parameters
    ----------
    name : str
        Cache key made of letters, digits and ``_`` (the caller's digest of what the code depends on).
    write_source : callable
        ``write_source(build_dir) -> Path`` writes the C source into ``build_dir`` (a private
        temporary directory) and returns its path. Called only when compiling.
    compiler : str, optional
        C compiler; default :func:`c_compiler`.
    flags, link_flags : sequence of str
        Put before the source and after the output of ``cc FLAGS -fPIC -shared SRC -o LIB LINK_FLAGS``.
        Compiler and flags are part of the key.
    timeout : float, optional
        Seconds the compiler may run before its process group is killed [s]; default no limit.

    Returns
    -------
    CompiledLibrary
        The library, loaded ``RTLD_LOCAL`` from bytes whose SHA-256 matches the record.

    Raises
    ------
    ParameterError
        ``name`` holds other characters than letters, digits and ``_``.
    CompileCacheError
        The cache directory is unsafe (see :func:`cache_directory`).
    CompileError
        No compiler, the compiler failed or timed out, or the loader refused the library.
    """
    if not _NAME.fullmatch(name):
        raise ParameterError(f"compiled library name: expected letters, digits and '_', got {name!r}")
    cc = compiler or c_compiler()
    if cc is None:
        raise CompileError("no C compiler found (gcc, cc or $CC)")
    cache = cache_directory()
    stem = _stem(name, cc, flags, link_flags)
    record = cache / f"{stem}.sha256"
    if record.exists() or record.is_symlink():
        digest = _read_record(record)
        path = cache / f"{stem}.{digest[:16]}.so" if digest else None
        handle = _load_verified(path, digest, cache) if digest else None
        if handle is not None:
            return CompiledLibrary(handle, path, digest)
        warnings.warn(f"compliantctl: the cached library {path or record} does not match the SHA-256 recorded "
                      "when it was compiled (truncated, corrupted or replaced); deleting it and compiling again",
                      CompileCacheWarning, stacklevel=2)
        for stale in (path, record):
            if stale is not None:
                stale.unlink(missing_ok=True)
    digest = _compile(cache, stem, write_source, cc, flags, link_flags, timeout)
    path = cache / f"{stem}.{digest[:16]}.so"
    handle = _load_verified(path, digest, cache)
    if handle is None:
        raise CompileError(f"{cache}: the library {stem} changed between compiling and loading; run again")
    return CompiledLibrary(handle, path, digest)


def _stem(name: str, compiler: str, flags: Sequence[str], link_flags: Sequence[str]) -> str:
    """``name`` plus a short digest of the compiler and flags (another toolchain, another file).

    Code compiled with ``-march=native`` runs only on CPUs with this one's instruction set, so its
    key holds :func:`_cpu_signature` as well (a cache shared between machines keeps one per CPU).
    """
    native = _cpu_signature() if "-march=native" in flags else None
    tools = repr((os.path.realpath(compiler), tuple(flags), tuple(link_flags), native)).encode()
    return f"{name}_{hashlib.sha256(tools).hexdigest()[:8]}"


@functools.cache
def _cpu_signature() -> str:
    """This CPU's model and instruction-set flags (what ``-march=native`` code depends on)."""
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    first = text.split("\n\n", 1)[0]
    lines = [line for line in first.splitlines() if line.split(":", 1)[0].strip() in
             ("vendor_id", "model name", "flags", "Features", "CPU implementer", "CPU part")]
    return f"{platform.machine()} " + " | ".join(lines)


def _private_directory(path: Path, what: str) -> Path:
    """Create ``path`` (mode 0700) if missing, check it is private, return its real path."""
    path = Path(os.path.abspath(path))
    try:
        missing = []
        probe = path
        while not (probe.exists() or probe.is_symlink()):
            missing.append(probe)
            probe = probe.parent
        for directory in reversed(missing):
            try:
                os.mkdir(directory, 0o700)
            except FileExistsError:  # another process created it meanwhile: checked below like any other
                pass
    except OSError as exc:
        raise CompileCacheError(f"{what} {path}: cannot be created ({exc.strerror}); set {CACHE_VARIABLE} to a "
                                "private directory of yours") from None
    real = Path(os.path.realpath(path))
    _check_private(real, what)
    return real


def _check_private(real: Path, what: str) -> None:
    """Raise :class:`CompileCacheError` unless ``real`` and the directories above it are private enough."""
    uid = os.getuid()
    try:
        st = os.stat(real)
    except OSError as exc:
        raise CompileCacheError(f"{what} {real}: cannot be read ({exc.strerror})") from None
    fix = f"use a private directory (mkdir -m 700) or set {CACHE_VARIABLE} to one"
    if not stat.S_ISDIR(st.st_mode):
        raise CompileCacheError(f"{what} {real}: is not a directory; {fix}")
    if st.st_uid != uid:
        raise CompileCacheError(f"{what} {real}: belongs to uid {st.st_uid}, not to you (uid {uid}); a library "
                                f"planted there would run as your code; {fix}")
    if st.st_mode & 0o022:
        raise CompileCacheError(f"{what} {real}: is writable by others (mode {stat.S_IMODE(st.st_mode):o}); a "
                                f"library planted there would run as your code; chmod 700 {real} or {fix}")
    for parent in real.parents:
        try:
            pst = os.stat(parent)
        except OSError as exc:
            raise CompileCacheError(f"{what} {real}: the directory above it, {parent}, cannot be read "
                                    f"({exc.strerror}); {fix}") from None
        if pst.st_uid not in (0, uid):
            raise CompileCacheError(f"{what} {real}: the directory above it, {parent}, belongs to uid "
                                    f"{pst.st_uid}, who could replace the cache; {fix}")
        if pst.st_mode & 0o022 and not pst.st_mode & stat.S_ISVTX:
            raise CompileCacheError(f"{what} {real}: the directory above it, {parent}, is writable by others "
                                    f"(mode {stat.S_IMODE(pst.st_mode):o}, no sticky bit), who could replace the "
                                    f"cache; {fix}")


def _fallback_directory(reason: str) -> Path:
    """A private ``mkdtemp`` directory for this process (removed at exit), announced once."""
    global _fallback
    if _fallback is None or not _fallback.is_dir():
        _fallback = Path(tempfile.mkdtemp(prefix="compliantctl-cache-"))
        atexit.register(shutil.rmtree, _fallback, True)
        warnings.warn(f"compliantctl: {reason}; compiling into the private temporary directory {_fallback} for "
                      f"this process instead (set {CACHE_VARIABLE} to keep compiled code)",
                      CompileCacheWarning, stacklevel=3)
    _check_private(Path(os.path.realpath(_fallback)), "the temporary compile cache")
    return _fallback


def _read_record(record: Path) -> str | None:
    """The hex SHA-256 in ``record``, or None if it is missing, a link, or not a digest."""
    data = _read_own_file(record)
    if data is None:
        return None
    text = data.decode("ascii", "replace").strip()
    return text if _HEX_DIGEST.fullmatch(text) else None


def _read_own_file(path: Path) -> bytes | None:
    """The bytes of ``path`` if it is a regular file of yours (links not followed), else None."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except OSError:
        return None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid():
            return None
        return f.read()


def _load_verified(path: Path | None, digest: str | None, cache: Path) -> ctypes.CDLL | None:
    """Load the library at ``path`` if its bytes have SHA-256 ``digest``; None if they do not."""
    if digest in _LOADED:
        return _LOADED[digest]
    data = _read_own_file(path) if path is not None else None
    if data is None or hashlib.sha256(data).hexdigest() != digest:
        return None
    fd, copy = tempfile.mkstemp(dir=cache, prefix=".load-", suffix=".so")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        lib = ctypes.CDLL(copy, mode=os.RTLD_LOCAL)
    except OSError as exc:  # e.g. a cache on a noexec mount
        raise CompileError(f"loading {path} failed: {exc}") from None
    finally:
        os.unlink(copy)  # the mapping stays; nothing is left on disk
    _LOADED[digest] = lib
    return lib


def _compile(cache: Path, stem: str, write_source: Callable[[Path], Path], cc: str, flags: Sequence[str],
             link_flags: Sequence[str], timeout: float | None) -> str:
    """Compile into a private build directory, move the library into place, record its digest."""
    _remove_orphan_builds(cache)
    build = Path(tempfile.mkdtemp(dir=cache, prefix=f".build-{stem}-{os.getpid()}-"))
    try:
        source = write_source(build)
        out = build / "library.so"
        _run_compiler([cc, *flags, "-fPIC", "-shared", str(source), "-o", str(out), *link_flags], stem, timeout)
        data = out.read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        os.chmod(out, 0o600)
        os.replace(out, cache / f"{stem}.{digest[:16]}.so")  # atomic: readers see all of it or none
        fd, tmp = tempfile.mkstemp(dir=build, prefix="record-")
        with os.fdopen(fd, "w") as f:
            f.write(digest + "\n")
        os.replace(tmp, cache / f"{stem}.sha256")
        return digest
    finally:
        shutil.rmtree(build, ignore_errors=True)


#: A build directory: ``.build-<stem>-<pid of the process compiling>-<mkdtemp suffix>``.
_BUILD_DIR = re.compile(r"\.build-[A-Za-z0-9_]+-(\d+)-[^/]+")


def _remove_orphan_builds(cache: Path) -> None:
    """Remove the build directories in ``cache`` whose process no longer runs (killed outright)."""
    for entry in cache.iterdir():
        match = _BUILD_DIR.fullmatch(entry.name)
        if match is None or not entry.is_dir() or entry.is_symlink():
            continue
        try:
            os.kill(int(match.group(1)), 0)
        except ProcessLookupError:
            shutil.rmtree(entry, ignore_errors=True)
        except (PermissionError, OverflowError, ValueError):
            pass  # alive under another user, or not a pid: leave it


def _run_compiler(cmd: list[str], stem: str, timeout: float | None) -> None:
    """Run ``cmd`` in its own process group; kill the whole group if interrupted or out of time."""
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        output, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        raise CompileError(f"compiling {stem} took longer than {timeout} s; the compiler was stopped") from None
    except BaseException:  # KeyboardInterrupt included: no orphan compiler
        _kill_group(proc)
        raise
    if proc.returncode != 0:
        raise CompileError(f"compiling {stem} failed ({cmd[0]}, exit {proc.returncode}): {output[-2000:]}")


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the compiler's process group and reap the compiler."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()
