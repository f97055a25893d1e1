"""What the command line does when something goes wrong: exit codes, one-line messages,
signals and temporary files.

- Bad input (:class:`~warp_rover.errors.InputError`, raised where the input is read):
  one line ``warp-rover: error: ...``, exit 2.
- SIGINT (Ctrl-C): the temporary files of unfinished writes are removed, one line,
  exit 130. SIGTERM: the same, exit 143 (128 + the signal's number, as shells report).
- Any other exception is a bug: one line naming it, exit 3, and its traceback in
  ``--out/error.log`` (or on stderr with ``--debug``), so a script can tell a bug from a
  scene without a plan (exit 1).

:func:`check_out_dir` validates ``--out`` before any work: an existing file, a path under
a file, a folder that cannot be written (read-only, no permission) are bad input, and
nothing is created.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError, echo

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_NO_PLAN",
    "EXIT_OK",
    "EXIT_SIGINT",
    "EXIT_SIGTERM",
    "Terminated",
    "check_out_dir",
    "handle_faults",
]

EXIT_OK = 0
EXIT_NO_PLAN = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_SIGINT = 128 + signal.SIGINT  # 130
EXIT_SIGTERM = 128 + signal.SIGTERM  # 143


class Terminated(BaseException):
    """Raised in the main thread by the SIGTERM handler: a BaseException, like
    KeyboardInterrupt, so that no ``except Exception`` swallows it on its way up and
    every ``atomic_path`` it passes removes its temporary file."""


def check_out_dir(out: str | os.PathLike, *, flag: str = "--out") -> Path:
    """Validate an output folder before any work: it is a folder that can be written,
    or a path that can be created as one (its first existing parent is a writable
    folder). Nothing is created.

    Raises:
        InputError: naming ``flag`` and the path.
    """
    text = os.fspath(out)
    if not text or "\x00" in text:
        raise InputError(f"{flag}: expected a folder path (not empty, no NUL), got {echo(text)}")
    path = Path(text)
    try:
        probe = path
        while not probe.exists():
            if probe.parent == probe:
                break
            probe = probe.parent
        if probe.exists() and not probe.is_dir():
            what = "an existing file" if probe == path else f"a path under the file {probe}"
            raise InputError(f"{flag}: expected a folder, got {what}: {echo(text)}")
        if not _writable(probe):
            why = "read-only" if probe == path else f"under the read-only folder {probe}"
            raise InputError(f"{flag}: expected a folder that can be written, got {why}")
    except OSError as e:  # a name too long, a loop of links
        raise InputError(
            f"{flag}: expected a usable folder path, got {echo(text)} ({e.strerror})"
        ) from None
    return path


def _writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder``: a probe file, removed at once (the
    permission bits do not say it for root, nor for a read-only or virtual filesystem)."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    try:
        fd, name = tempfile.mkstemp(prefix=".warp-rover-probe-", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(name)
    return True


def _raise_terminated(signum, frame):
    raise Terminated(signum)


@contextlib.contextmanager
def _sigterm_raises():
    """SIGTERM raises :class:`Terminated` in the main thread while the command runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _error_log(args, text: str) -> Path | None:
    """Write ``text`` to ``--out/error.log`` when the command has an output folder;
    return the path written, None when there is none or it cannot be written."""
    out = getattr(args, "out", None)
    if not out or getattr(args, "command", None) == "bench":
        return None
    from ..io.atomic import atomic_path

    path = Path(out) / "error.log"
    try:
        with atomic_path(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    except OSError:
        return None
    return path


def handle_faults(run: Callable[[], int], args) -> int:
    """Run a command and map what it raises to the exit codes above."""
    from ..io.atomic import remove_temporaries

    def say(line: str) -> None:
        print(f"warp-rover: {line}", file=sys.stderr, flush=True)

    try:
        with _sigterm_raises():
            return run()
    except InputError as e:
        say(f"error: {e}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        n = remove_temporaries()
        say(f"interrupted (SIGINT); {n} temporary file(s) removed")
        return EXIT_SIGINT
    except Terminated:
        n = remove_temporaries()
        say(f"terminated (SIGTERM); {n} temporary file(s) removed")
        return EXIT_SIGTERM
    except Exception as e:  # a bug: not bad input, not "no plan"
        remove_temporaries()
        text = traceback.format_exc()
        name = f"{type(e).__name__}: {' '.join(str(e).split())[:160]}"
        if getattr(args, "debug", False):
            print(text, file=sys.stderr, end="")
            say(f"internal error: {name}")
        else:
            log = _error_log(args, text)
            where = f"traceback in {log}" if log is not None else "rerun with --debug"
            say(f"internal error: {name} ({where})")
        return EXIT_INTERNAL
