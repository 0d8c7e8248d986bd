"""The one way sheetlab writes an output file: under a temporary name, then renamed.

Every output (tables, HDF5 trajectories, videos, figures, JSON) is written to
``temp_path(final)`` -- ``.<stem>.<pid>.part<suffix>`` in the same folder, a
pattern ``.gitignore`` knows (``.*.part*``) -- flushed to disk, and moved into
place with :func:`os.replace`, so a reader never sees half a file and a failure
leaves neither the output nor the temporary file behind::

    with atomic_output(path) as tmp:
        df.to_csv(tmp, index=False)

Outputs that belong together are committed together (all or none)::

    with atomic_outputs([video, table]) as (tmp_video, tmp_table):
        ...

An output folder is written the same way (:func:`atomic_dir`): filled under
its temporary name and renamed into place at the end (into an existing folder,
its files are moved in one by one, replacing their namesakes only).

The temporary name keeps the final suffix, so writers that pick their format
from it (OpenCV, matplotlib) behave as for the final name.

Every final path is checked again when it is committed: an existing path that
is not a regular file (a FIFO, a device, a socket, a link to one) is refused,
never replaced, inside output folders too; with ``exclusive=True`` an output
that appeared meanwhile (another process writing the same file) is refused
rather than replaced (the rename is a hard link, which cannot clobber).

A full disk: :func:`check_space` refuses, before the work, an output larger
than the free space or the file-size limit (``RLIMIT_FSIZE``); an HDF5 file
whose write failed is never closed again by the library (closing it, or
letting it be collected, crashes HDF5): tables are built in memory and written
by Python (:func:`hdf5_file`); :class:`sheetlab.trajectory_file.TrajectoryWriter`
checks the space before each save, turns a failed write into an ``OSError`` and
keeps the dead handle (:func:`keep_failed_handle`) so that the command line can
exit without HDF5's teardown (:func:`has_failed_handles`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

from .errors import InputError, OutputExistsError

__all__ = ["check_writable", "temp_path", "commit", "atomic_output", "atomic_outputs",
           "write_text_atomic", "write_json_atomic", "atomic_dir", "remove_stale_temps",
           "TEMP_MARK", "track_temp", "untrack_temp", "remove_tracked_temps", "check_space",
           "space_left", "hdf5_file", "write_failed", "keep_failed_handle",
           "has_failed_handles", "refuse_special", "verify_video"]

#: What every temporary name contains (``.gitignore``: ``.*.part*``).
TEMP_MARK = ".part"


#: Temporary files and folders in flight (this process): what
#: :func:`remove_tracked_temps` deletes when the command line ends on a signal
#: or an error that skipped a writer's own clean-up.
_LIVE: set[Path] = set()


def track_temp(path: str | os.PathLike) -> Path:
    """Note a temporary file or folder as in flight (see :func:`remove_tracked_temps`)."""
    p = Path(path)
    _LIVE.add(p)
    return p


def untrack_temp(path: str | os.PathLike) -> None:
    """The temporary path was committed or removed."""
    _LIVE.discard(Path(path))


def remove_tracked_temps() -> None:
    """Delete every temporary file or folder still in flight (last line of defence)."""
    for p in list(_LIVE):
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)
            else:
                p.unlink(missing_ok=True)
        _LIVE.discard(p)


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (``None`` for a regular file)."""
    for test, word in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISDIR, "a folder")):
        if test(mode):
            return word
    return None if stat.S_ISREG(mode) else "not a regular file"


def refuse_special(path: str | os.PathLike) -> None:
    """Raise ``InputError`` if ``path`` exists and is not a regular file (a link is
    followed; a dangling link is refused too): such an output is never replaced."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        if os.path.islink(p):
            raise InputError(f"output path {str(p)!r} is a dangling symbolic link") from None
        return
    except OSError as exc:
        raise InputError(f"output path {str(p)!r}: {exc.strerror or exc}") from None
    kind = _kind(st.st_mode)
    if kind is not None:
        raise InputError(f"output path {str(p)!r} is {kind}, not a regular file")


def check_writable(path: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Validate an output file path before any work starts (nothing is created).

    An output must be absent or a regular file (a symlink is followed: it must
    lead to a regular file); device nodes, FIFOs, sockets and folders are
    refused, so nothing but the named output is ever replaced.

    Raises
    ------
    OutputExistsError
        The file exists and ``overwrite`` is false.
    InputError
        The path is a folder, a device, a FIFO, a socket (or a link to one), a
        dangling link, or its folder is missing or not writable.
    """
    p = Path(path)
    try:
        st = os.stat(p)  # follows a symlink
    except FileNotFoundError:
        st = None
        if os.path.islink(p):
            raise InputError(f"output path {str(p)!r} is a dangling symbolic link") from None
    except OSError as exc:
        raise InputError(f"output path {str(p)!r}: {exc.strerror or exc}") from None
    if st is not None:
        kind = _kind(st.st_mode)
        if kind is not None:
            raise InputError(f"output path {str(p)!r} is {kind}, not a regular file")
    if st is not None and not overwrite:
        raise OutputExistsError(f"output file {str(p)!r} exists")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"output folder {str(parent)!r} does not exist")
    probe_writable(parent)
    return p


def probe_writable(folder: str | os.PathLike) -> None:
    """Raise ``InputError`` unless a file can be created in ``folder`` (tried for real:
    ``os.access`` says yes to root everywhere)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".sheetlab-probe.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"cannot create files in {str(folder)!r}: "
                         f"{exc.strerror or exc}") from None


def temp_path(path: str | os.PathLike) -> Path:
    """The temporary name of ``path``: ``<folder>/.<stem>.<pid>.part<suffix>``."""
    p = Path(path)
    return p.with_name(f".{p.stem}.{os.getpid()}{TEMP_MARK}{p.suffix}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


def remove_stale_temps(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files of ``path`` left by writers that no longer run.

    A process killed outright (SIGKILL, an out-of-memory kill) while writing
    cannot clean up; its temporary file carries its pid, so the next writer of
    the same output removes it. Temporary files of running processes stay.
    """
    p = Path(path)
    removed = []
    prefix, suffix = f".{p.stem}.", f"{TEMP_MARK}{p.suffix}"
    for cand in p.parent.glob(f".{p.stem}.*{TEMP_MARK}*"):
        pid = cand.name[len(prefix):-len(suffix)] if cand.name.endswith(suffix) else ""
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            with contextlib.suppress(OSError):
                if cand.is_dir():
                    shutil.rmtree(cand)
                else:
                    cand.unlink()
                removed.append(cand)
    return removed


def _fsync(path: Path) -> None:
    """Flush a written file's data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _place(tmp: Path, path: Path, exclusive: bool) -> None:
    """Rename ``tmp`` to ``path``; ``exclusive``: only if ``path`` does not exist (a hard
    link cannot replace a file, so two writers racing for one output cannot both win)."""
    refuse_special(path)
    if not exclusive:
        os.replace(tmp, path)
        return
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise OutputExistsError(f"output file {str(path)!r} exists (another process wrote "
                                "it meanwhile)") from None
    except OSError as exc:  # a file system without hard links: the test and rename
        if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        if os.path.lexists(path):
            raise OutputExistsError(f"output file {str(path)!r} exists") from None
        os.replace(tmp, path)
        return
    os.unlink(tmp)


def commit(tmp: str | os.PathLike, path: str | os.PathLike, *,
           exclusive: bool = False) -> Path:
    """Flush ``tmp`` to disk and rename it to ``path`` (atomic on one file system).

    ``exclusive``: refuse (``OutputExistsError``) if ``path`` exists by now.
    """
    tmp, path = Path(tmp), Path(path)
    _fsync(tmp)
    _place(tmp, path, exclusive)
    return path


@contextlib.contextmanager
def atomic_outputs(paths: Sequence[str | os.PathLike], *,
                   exclusive: bool = False) -> Iterator[list[Path]]:
    """Yield temporary paths for ``paths``; on success move all of them into place.

    On any exception (in the body, or while flushing) every temporary file is
    removed and no final path is touched. A temporary file the body did not
    create is skipped at commit (the body may write fewer outputs than named).
    A final path that is a FIFO, device, socket or a link to one is refused
    (``InputError``) before the body runs and again before anything is moved;
    ``exclusive``: a final path that exists at commit is refused
    (``OutputExistsError``), not replaced.
    """
    finals = [Path(p) for p in paths]
    for f in finals:
        refuse_special(f)
        remove_stale_temps(f)
    tmps = [track_temp(temp_path(p)) for p in finals]
    try:
        yield tmps
        written = [(t, f) for t, f in zip(tmps, finals) if t.exists()]
        for t, _ in written:
            _fsync(t)
        for _, f in written:
            refuse_special(f)
            if exclusive and os.path.lexists(f):
                raise OutputExistsError(f"output file {str(f)!r} exists (another process "
                                        "wrote it meanwhile)")
        for t, f in written:
            _place(t, f, exclusive)
    finally:
        for t in tmps:
            with contextlib.suppress(FileNotFoundError):
                t.unlink()
            untrack_temp(t)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, *, exclusive: bool = False) -> Iterator[Path]:
    """:func:`atomic_outputs` for one file: ``with atomic_output(p) as tmp: write(tmp)``."""
    with atomic_outputs([path], exclusive=exclusive) as (tmp,):
        yield tmp


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; return the path."""
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json_atomic(path: str | os.PathLike, obj) -> Path:
    """Write ``obj`` as indented JSON (no NaN) to ``path`` atomically; return the path."""
    import json

    return write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a fresh temporary folder for ``path``; on success its files land in ``path``.

    A new ``path`` is the temporary folder renamed. Into an existing ``path``
    (a command run with ``--overwrite``) the new files are moved one by one,
    each replacing its namesake, and every other file there is left alone. On
    any exception the temporary folder is deleted and ``path`` is untouched.
    """
    final = Path(path)
    if os.path.lexists(final) and not final.is_dir():
        raise InputError(f"output folder {str(final)!r} exists and is not a folder")
    tmp = track_temp(temp_path(final))
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        files = [f for f in tmp.rglob("*") if f.is_file()]
        for f in files:
            _fsync(f)
        if not final.exists():
            os.replace(tmp, final)
        else:
            for f in files:  # refuse before moving anything: only regular files are replaced
                dest = final / f.relative_to(tmp)
                if os.path.lexists(dest):
                    check_writable(dest, overwrite=True)
            for f in files:
                dest = final / f.relative_to(tmp)
                dest.parent.mkdir(parents=True, exist_ok=True)
                os.replace(f, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        untrack_temp(tmp)


# -- a full disk -------------------------------------------------------------------

def space_left(folder: str | os.PathLike, *, file: str | os.PathLike | None = None) -> float:
    """Bytes that can still be written in ``folder``: the free space (for this user),
    and, if smaller, the file-size limit (``RLIMIT_FSIZE``) less ``file``'s size."""
    import resource

    try:
        st = os.statvfs(folder)
        free = float(st.f_bavail) * float(st.f_frsize)
    except OSError:
        free = float("inf")
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if soft != resource.RLIM_INFINITY:
        size = 0
        if file is not None:
            with contextlib.suppress(OSError):
                size = os.path.getsize(file)
        free = min(free, float(soft - size))
    return free


def check_space(folder: str | os.PathLike, nbytes: float, *, what: str) -> None:
    """Raise ``InputError`` when ``what`` (``nbytes`` bytes, an upper estimate) cannot
    fit in ``folder`` (:func:`space_left`), before any of it is written."""
    left = space_left(folder)
    if nbytes > left:
        raise InputError(f"{what} needs up to {nbytes / 1e6:.3g} MB but only "
                         f"{max(left, 0) / 1e6:.3g} MB can be written in {str(folder)!r} "
                         "(free space or file-size limit)")


def verify_video(path: str | os.PathLike, n_frames: int, shape: tuple[int, int], *,
                 name: str | os.PathLike | None = None) -> None:
    """Read a just-written video back and raise ``OSError`` unless it holds ``n_frames``
    decodable frames of ``shape`` (H, W): OpenCV's writer reports no failed write (a
    full disk leaves a truncated file), so a video is checked before it is committed."""
    from imaging._cv import cv2

    cap = cv2.VideoCapture(os.fspath(path))
    count = 0
    try:
        while cap.isOpened():
            ok, frame = cap.read()
            if not ok:
                break
            if frame.shape[:2] != tuple(shape):
                break
            count += 1
    finally:
        cap.release()
    if count != n_frames:
        raise OSError(f"writing {str(name or path)!r} failed: {count} of its {n_frames} frames "
                      "can be read back (the disk is full or the file-size limit was reached?)")


#: HDF5 handles whose write failed: never closed or collected again (HDF5 crashes)
_FAILED: list = []


def keep_failed_handle(*objs) -> None:
    """Keep HDF5 objects whose write failed alive until the process ends."""
    _FAILED.extend(objs)


def has_failed_handles() -> bool:
    """Whether the process holds HDF5 handles it must not finalize (exit with ``os._exit``)."""
    return bool(_FAILED)


def write_failed(path: str | os.PathLike, exc: BaseException) -> OSError:
    """The one-line ``OSError`` for a failed write of ``path`` (a full disk, mostly)."""
    text = str(exc)
    code = errno.EFBIG if ("File too large" in text or "errno = 27" in text
                           or getattr(exc, "errno", None) == errno.EFBIG) else errno.ENOSPC
    err = OSError(f"writing {str(path)!r} failed ({os.strerror(code)}: the disk is full or "
                  "the file-size limit was reached)")
    err.errno = code
    return err


@contextlib.contextmanager
def hdf5_file(path: str | os.PathLike, *, name: str | os.PathLike | None = None) -> Iterator:
    """An HDF5 file built in memory for a block, then written to ``path`` in one go.

    HDF5 never writes to disk itself here (it reports some failed writes only
    while an object is collected, and then crashes): the file is an in-memory
    image (``h5py.File`` on a ``BytesIO``) that Python writes to ``path`` at the
    end, so a full disk is an ordinary ``OSError``. For outputs that fit in
    memory (tables); ``path`` is normally the temporary name of
    :func:`atomic_output`, and ``name`` the output's own (for the message).
    """
    import io

    import h5py

    buf = io.BytesIO()
    f = h5py.File(buf, "w")
    try:
        yield f
    finally:
        f.close()
    try:
        with open(path, "wb") as fh:
            fh.write(buf.getbuffer())
    except OSError as exc:
        raise write_failed(path if name is None else name, exc) from None


def _give_up(f, *, keep: bool) -> None:
    try:
        f.close()
    except Exception:  # closing a file whose write failed fails too
        keep = True
    if keep:
        keep_failed_handle(f)
