"""A private X server for windows without a desktop: tests, benchmarks, screenshots.

``with xvfb_display() as display:`` starts ``Xvfb`` on a free display number (Xvfb
picks it and reports it through ``-displayfd``), yields ``":N"``, and stops the
server afterwards. The caller passes ``DISPLAY`` to the process that opens windows;
this process's environment is not changed. Under Xvfb, OpenGL is Mesa llvmpipe
through GLX.
"""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import subprocess
import tempfile
from collections.abc import Iterator

from rif.errors import InputError

START_TIMEOUT_S = 20.0  # Xvfb reports its display within a second; slow CI gets slack


class XvfbError(InputError):
    """``Xvfb`` is not installed or does not start; the message says how to get it."""


def find_xvfb() -> str | None:
    """The path of the ``Xvfb`` executable, or None."""
    return shutil.which("Xvfb")


@contextlib.contextmanager
def xvfb_display(width: int = 1280, height: int = 1024) -> Iterator[str]:
    """Run ``Xvfb`` on a free display for the duration of the block; yields ``":N"``."""
    exe = find_xvfb()
    if exe is None:
        raise XvfbError("Xvfb is not on PATH: install it (Debian/Ubuntu: apt-get install "
                              "xvfb xauth)")
    read_fd, write_fd = os.pipe()
    log = tempfile.TemporaryFile()
    proc = subprocess.Popen(
        [exe, "-displayfd", str(write_fd), "-screen", "0", f"{width}x{height}x24",
         "-nolisten", "tcp", "-noreset"],
        pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=log,
    )
    os.close(write_fd)
    try:
        number = _read_display(read_fd, proc, log)
        yield f":{number}"
    finally:
        os.close(read_fd)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def _read_display(fd: int, proc: subprocess.Popen, log) -> int:
    text = b""
    while not text.endswith(b"\n"):
        ready, _, _ = select.select([fd], [], [], START_TIMEOUT_S)
        chunk = os.read(fd, 64) if ready else b""
        if not chunk:
            proc.kill()
            proc.wait()
            log.seek(0)
            err = log.read()
            detail = " ".join(err.decode(errors="replace").split())[-300:]
            raise XvfbError(f"Xvfb did not start within {START_TIMEOUT_S:.0f} s: "
                                  f"{detail or 'no output'}")
        text += chunk
    return int(text.strip())
