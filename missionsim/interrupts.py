"""Who stopped missionsim: a signal (Ctrl-C, SIGTERM) or plugin code (``SystemExit``,
``KeyboardInterrupt`` raised by a hook or a component).

The command line runs inside :func:`handlers`: SIGINT raises
:class:`Interrupted` and SIGTERM :class:`Terminated`, both ``KeyboardInterrupt``, so every place
that stops cleanly on Ctrl-C stops cleanly on SIGTERM too, and a plain ``KeyboardInterrupt`` is
known to come from code, not from the keyboard.  :func:`plugin_code` turns a ``SystemExit`` (any
code, 0 included) or a code-raised ``KeyboardInterrupt`` into a
:class:`~missionsim.errors.PluginError` naming the plugin whose frame raised it, so a mission
never ends with exit 0 and an empty folder, and a campaign worker records the run as failed
instead of dying with a traceback.  Standard library only (the command line imports it at
start-up).
"""

from __future__ import annotations

import signal
import sys
import threading
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType, TracebackType

from missionsim.errors import PluginError, RunTimeout

__all__ = ["Interrupted", "Terminated", "handlers", "plugin_code", "plugin_stop",
           "stopped_by_code", "time_limit"]

#: missionsim's own package folder: frames outside it (and outside the standard library and
#: site-packages it runs on) are a plugin's
_PACKAGE = Path(__file__).resolve().parent


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT), raised by the handler that :func:`handlers` installs."""


class Terminated(KeyboardInterrupt):
    """SIGTERM: stops like Ctrl-C, and the command line exits 143 (128 + 15)."""


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    if _swallowed_at(frame):
        _once_more(signum)
        return
    raise Interrupted()


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    if _swallowed_at(frame):
        _once_more(signum)
        return
    raise Terminated()


#: How long a signal that arrived where its exception would be lost waits to come again.
RETRY_SECONDS = 0.05


def _swallowed_at(frame: FrameType | None) -> bool:
    """Whether an exception raised at ``frame`` would be printed and dropped: Python runs a
    handler between any two bytecodes, a finaliser's (``__del__``) and a weak reference's
    callback included (importlib's module locks have one), and an exception there is
    "ignored".  A SIGTERM was once lost that way at the start of a run."""
    if frame is None:
        return False
    code = frame.f_code
    return code.co_name == "__del__" or code.co_filename.startswith("<frozen importlib")


def _once_more(signum: int) -> None:
    """Deliver ``signum`` to this process again shortly, from a thread: the main thread is
    then past the finaliser, and the handler raises."""
    import os

    timer = threading.Timer(RETRY_SECONDS, os.kill, (os.getpid(), signum))
    timer.daemon = True
    timer.start()


@contextmanager
def handlers() -> Iterator[None]:
    """Inside, SIGINT raises :class:`Interrupted` and SIGTERM :class:`Terminated` (main thread
    only; a signal the process ignores stays ignored); the previous handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig, ours in ((signal.SIGINT, _on_sigint), (signal.SIGTERM, _on_sigterm)):
        if before[sig] is not signal.SIG_IGN:
            signal.signal(sig, ours)
    try:
        yield
    finally:
        for sig, old in before.items():
            if old is not None:
                signal.signal(sig, old)


def reset_in_worker() -> None:
    """A forked worker: Ctrl-C is the parent's (ignored here), SIGTERM ends the process as it
    always did (the parent stops its workers with it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stopped_by_code(exc: BaseException) -> bool:
    """True when ``exc`` stops the process but no signal caused it: a ``SystemExit``, or a
    ``KeyboardInterrupt`` where none can come from the keyboard (Ctrl-C is ignored in this
    process or this is not the main thread), or raised by a plugin's frame where Ctrl-C raises
    :class:`Interrupted` (:func:`handlers`)."""
    if isinstance(exc, SystemExit):
        return True
    if not isinstance(exc, KeyboardInterrupt) or isinstance(exc, (Interrupted, Terminated)):
        return False
    if threading.current_thread() is not threading.main_thread():
        return True
    handler = signal.getsignal(signal.SIGINT)
    if handler is signal.SIG_IGN:
        return True
    # Ctrl-C raises Interrupted here: a plain one raised by a plugin's frame is that plugin's
    return handler is _on_sigint and _raiser(_innermost(exc).__traceback__) is not None


def _is_plugin_file(filename: str) -> bool:
    """A frame of plugin code: a registered plugin's module, or a file outside missionsim, the
    standard library and the installed packages (a plugin module on ``MISSIONSIM_PLUGINS``)."""
    if filename.startswith("<"):
        return False
    if _owner_of_file(filename) is not None:
        return True
    path = Path(filename).resolve()
    stdlib = Path(traceback.__file__).resolve().parent
    installed = {"site-packages", "dist-packages"} & set(path.parts)
    return not (installed or _PACKAGE in path.parents or stdlib in path.parents)


def _owner_of_file(filename: str) -> str | None:
    """The registered plugin whose module is ``filename``, if the plugin manager knows one."""
    plugins = sys.modules.get("missionsim.plugins")  # never import (or build) it here
    reg = getattr(plugins, "_REGISTRY", None)
    if reg is None or reg.pm is None:
        return None
    target = Path(filename).resolve()
    for name, plugin in reg.pm.list_name_plugin():
        module = plugin if hasattr(plugin, "__file__") else sys.modules.get(
            type(plugin).__module__)
        file = getattr(module, "__file__", None)
        if file and Path(file).resolve() == target:
            return str(name)
    return None


def _innermost(exc: BaseException) -> BaseException:
    """The original exception: SimPy re-raises a process's exception from its own frame, with
    the original as its cause."""
    while exc.__cause__ is not None:
        exc = exc.__cause__
    return exc


def _raiser(tb: TracebackType | None) -> tuple[str, str] | None:
    """(plugin, ``file:line in function``) of the innermost frame of plugin code, or None."""
    frames = traceback.extract_tb(tb)
    for frame in reversed(frames):
        if _is_plugin_file(frame.filename):
            where = f"{Path(frame.filename).name}:{frame.lineno} in {frame.name}"
            owner = _owner_of_file(frame.filename) or Path(frame.filename).stem
            return owner, where
    return None


def plugin_stop(exc: BaseException) -> PluginError:
    """The one-line error of a ``SystemExit`` or ``KeyboardInterrupt`` raised by code: names
    the plugin (the innermost frame outside missionsim and the libraries), or the frame."""
    what = f"{type(exc).__name__}({', '.join(map(repr, exc.args))})"
    exc = _innermost(exc)
    found = _raiser(exc.__traceback__)
    if found is None:
        frames = traceback.extract_tb(exc.__traceback__)
        at = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
        return PluginError(f"{what} was raised{at}: a hook or component must raise an "
                           "exception, not stop the process")
    owner, where = found
    return PluginError(f"plugin {owner}: raised {what} (at {where}); a hook or component must "
                       "raise an exception, not stop the process")


@contextmanager
def plugin_code() -> Iterator[None]:
    """Inside, a ``SystemExit`` or a code-raised ``KeyboardInterrupt`` (:func:`stopped_by_code`)
    becomes the :class:`~missionsim.errors.PluginError` of :func:`plugin_stop`; Ctrl-C and
    SIGTERM pass through."""
    try:
        yield
    except (SystemExit, KeyboardInterrupt) as exc:
        if not stopped_by_code(exc):
            raise
        raise plugin_stop(exc) from None


def timeout_text(seconds: float) -> str:
    """The error of a run stopped by its ``limits.run_seconds``."""
    return f"the mission took more than limits.run_seconds = {seconds:g} s"


@contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Raise :class:`~missionsim.errors.RunTimeout` inside once ``seconds`` of wall time have
    passed (a real-time timer, SIGALRM: a hook that sleeps is woken).  Nothing when ``seconds``
    is None, off the main thread, or when SIGALRM is someone else's; a campaign's supervisor
    stops a worker that does not return (:class:`missionsim.campaign.executors.ProcessPool`)."""
    usable = (seconds is not None and hasattr(signal, "setitimer")
              and threading.current_thread() is threading.main_thread()
              and signal.getsignal(signal.SIGALRM) in (signal.SIG_DFL, None))
    if not usable:
        yield
        return
    assert seconds is not None

    def expired(signum: int, frame: FrameType | None) -> None:
        raise RunTimeout(timeout_text(seconds))

    signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
