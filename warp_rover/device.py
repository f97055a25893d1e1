"""Warp start-up for a device: quiet on a machine without a GPU.

Warp's native library probes for the CUDA driver when the runtime starts and, on a
machine without one, prints ``Warp CUDA warning: Could not find or load the NVIDIA CUDA
driver`` straight to file descriptor 2 from C (``warp.config.log_level`` does not reach
it, and Warp has no setting to skip the probe). A CPU user did not ask for CUDA, so
:func:`init_warp` starts the runtime for ``"cpu"`` with descriptor 2 sent to a temporary
file, then puts it back and replays everything it caught except that one line: a real
error printed during start-up still reaches stderr. For a CUDA device nothing is hidden.
"""

from __future__ import annotations

import os
import sys
import tempfile

from .errors import InputError

__all__ = ["CUDA_DRIVER_NOTE", "check_device", "init_warp"]

#: Start of the line Warp prints at start-up when no CUDA driver can be loaded.
CUDA_DRIVER_NOTE = "Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"


def _is_cpu(device: str) -> bool:
    return str(device).split(":", 1)[0] == "cpu"


def init_warp(device: str = "cpu") -> None:
    """Start Warp's runtime once per process; for ``"cpu"``, without the CUDA-driver note.

    Safe to call again (it returns at once when the runtime is up) and from any thread;
    the redirection of descriptor 2 lasts only while the runtime starts.
    """
    import warp as wp
    from warp._src import context

    if context.runtime is not None:
        return
    # Warp's module-load messages would interleave with the CLI's progress on stderr.
    if wp.config.log_level < wp.LOG_WARNING:
        wp.config.log_level = wp.LOG_WARNING
    if not _is_cpu(device):
        wp.init()
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            text = caught.read().decode("utf-8", errors="replace")
    kept = [
        line for line in text.splitlines(keepends=True) if not line.startswith(CUDA_DRIVER_NOTE)
    ]
    if kept:
        sys.stderr.write("".join(kept))
        sys.stderr.flush()


def check_device(device: str, key: str = "--device") -> None:
    """Start Warp for ``device`` and refuse a CUDA device this machine does not have.

    Raises:
        InputError: naming ``key``, when ``device`` is not ``cpu`` and no CUDA device is
            available.
    """
    init_warp(device)
    if _is_cpu(device):
        return
    import warp as wp

    if not wp.is_cuda_available():
        raise InputError(f"{key}: expected cpu here, no CUDA device is available ({device!r})")
