"""Where a command's output goes, checked before the work starts.

A mission can take minutes; a bad output path found only at its end would
lose it.  So every command checks its output paths first and reports a bad
one as an :class:`~flykites.errors.InputError` (one line, exit 2).

``flykites run --out DIR`` replaces DIR whole with the new run (a rerun must
not mix old and new files).  It only ever replaces a folder that an earlier
run wrote (one holding ``metrics.json``) or an empty one: any other folder is
refused, never deleted.  Folders other commands write into (``compare``,
``soak``, ``bench``) are reused as they are; only a file in the way is refused.
"""

import contextlib
import os
import shutil
import signal
import tempfile
import threading
from typing import Iterator, List, Optional

from .errors import InputError

RUN_MARKER = "metrics.json"   # what makes a folder "the folder of an earlier run"


def _creatable_parent(path: str, field: str, shown: str) -> None:
    """The nearest existing ancestor of ``path`` is a folder we may write in."""
    p = os.path.dirname(path)
    while p and not os.path.exists(p):
        p = os.path.dirname(p)
    p = p or os.sep
    if not os.path.isdir(p):
        raise InputError(shown, f"{p} is a file, so no folder can be made below it", field=field)
    if not os.access(p, os.W_OK | os.X_OK):
        raise InputError(shown, f"cannot write in {p}", field=field)


def check_output_folder(out: str, field: str = "--out") -> str:
    """The absolute path of a folder a command creates or reuses (compare,
    soak, bench): refused when a file is in the way or it cannot be made."""
    real = os.path.realpath(out)
    if os.path.exists(real) and not os.path.isdir(real):
        raise InputError(out, "exists and is not a folder", field=field)
    if not os.path.exists(real):
        _creatable_parent(real, field, out)
    elif not os.access(real, os.W_OK | os.X_OK):
        raise InputError(out, "cannot write in this folder", field=field)
    return real


def check_output_file(path: str, field: str = "--out") -> str:
    """The absolute path of a file a command writes: refused when it is a
    folder or its folder cannot be made."""
    real = os.path.realpath(path)
    if os.path.isdir(real):
        raise InputError(path, "is a folder; give a file name", field=field)
    _creatable_parent(real, field, path)
    return real


def check_run_folder(out: str, field: str = "--out") -> str:
    """The absolute path of the folder ``flykites run`` will replace with its
    outputs: new, empty, or written by an earlier run (see the module docstring).
    A symbolic link is followed: the run goes where it points."""
    real = check_output_folder(out, field)
    cwd = os.path.realpath(os.getcwd())
    if real == cwd or cwd.startswith(real.rstrip(os.sep) + os.sep):
        raise InputError(out, "is the current folder (or holds it); give the run a folder of its own",
                         field=field)
    if os.path.isdir(real) and os.listdir(real) and not os.path.isfile(os.path.join(real, RUN_MARKER)):
        raise InputError(out, f"is not empty and holds no earlier run ({RUN_MARKER}); nothing was deleted: "
                              "give a new or empty folder", field=field)
    return real


def bag_target(bag: str, out: Optional[str]) -> str:
    """Where ``--bag`` is written: a relative path lies inside ``--out`` when one
    is given (sub-folders kept), else it is relative to the current folder."""
    if out and not os.path.isabs(bag):
        return os.path.join(os.path.realpath(out), bag)
    return os.path.abspath(bag)


def check_bag_path(bag: str, out: Optional[str]) -> str:
    """:func:`bag_target`, refused when it is a folder or cannot be created."""
    target = bag_target(bag, out)
    if os.path.isdir(target):
        raise InputError(bag, "is a folder; give a file name such as mission.bag", field="--bag")
    if out and not os.path.isabs(bag):
        # inside --out: its folders are made with the run's other outputs
        if os.path.normpath(bag).split(os.sep)[0] == os.pardir:
            raise InputError(bag, "a relative --bag with --out must stay inside the --out folder",
                             field="--bag")
    else:
        _creatable_parent(target, "--bag", bag)
    return target


_HELD_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name))


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back while the run folder is being created,
    moved or removed: a signal that comes meanwhile is acted on right after
    (its handler then runs, e.g. raises KeyboardInterrupt), so no temporary
    folder is left behind and an earlier run is never lost half-way through
    its replacement.  Only the main thread can do this; elsewhere a no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: List[int] = []
    previous = {}
    try:
        for sig in _HELD_SIGNALS:
            if signal.getsignal(sig) is not None:       # None: a handler set outside Python, left alone
                previous[sig] = signal.signal(sig, lambda signum, frame: came.append(signum))
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in dict.fromkeys(came):
            handler = previous[sig]
            if callable(handler):
                handler(sig, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), sig)


def new_staging_folder(real_out: str) -> str:
    """A fresh hidden folder beside ``real_out`` to write a run into, with the
    permissions a plain ``mkdir`` would give (``mkdtemp`` makes it private).
    Remove it with :func:`remove_staging_folder` if the run is not moved in."""
    parent = os.path.dirname(real_out)
    os.makedirs(parent, exist_ok=True)
    with signals_held():
        tmp = tempfile.mkdtemp(prefix=".flykites-", dir=parent)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o777 & ~mask)
    return tmp


def remove_staging_folder(staged: str) -> None:
    """Delete a staging folder of :func:`new_staging_folder` (a failed or
    interrupted write); a second Ctrl-C does not stop the deletion half-way."""
    with signals_held():
        shutil.rmtree(staged, ignore_errors=True)


def replace_run_folder(staged: str, real_out: str) -> None:
    """Move the finished ``staged`` folder to ``real_out``.  An earlier run there
    is moved aside first and deleted only once the new one is in place; a folder
    that became something else during the run is left alone (InputError, the new
    run kept in ``staged``)."""
    if os.path.lexists(real_out):
        try:
            check_run_folder(real_out)
        except InputError as exc:
            raise InputError(real_out, f"{exc.message}; this run is kept in {staged}", field="--out") from None
    with signals_held():
        if os.path.isdir(real_out):
            aside = tempfile.mkdtemp(prefix=".flykites-old-", dir=os.path.dirname(real_out))
            os.rmdir(aside)
            os.replace(real_out, aside)
            os.replace(staged, real_out)
            shutil.rmtree(aside, ignore_errors=True)
        else:
            os.replace(staged, real_out)


__all__ = ["RUN_MARKER", "check_output_folder", "check_output_file", "check_run_folder", "bag_target", "check_bag_path",
           "new_staging_folder", "remove_staging_folder", "replace_run_folder", "signals_held"]
