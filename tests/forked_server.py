"""Live study servers forked from a process that has imported the app once per test session.

``uvicorn app.main:create_app --factory`` as a fresh subprocess imports the app first: 3-5 s on
a quiet machine, 12-19 s on a loaded one, paid by every live server of the suite (and again by
every restart). Here a :mod:`multiprocessing` forkserver imports ``app.main`` and uvicorn once,
and each server is a process forked from it: still a real uvicorn process of its own on its own
loopback port, with the environment the test process has when it starts the server, killed by
SIGKILL or stopped by SIGTERM like the subprocess, but up in well under a second.

:class:`ForkedProcess` has the few methods of :class:`subprocess.Popen` that
``tests/conftest.py``'s ``LiveServer`` uses.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import subprocess
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# imported once in the forkserver; uvicorn imports its protocol and loop modules lazily
PRELOAD = [
    "app.main",
    "uvicorn",
    "uvicorn.main",
    "uvicorn.lifespan.on",
    "uvicorn.loops.auto",
    "uvicorn.loops.asyncio",
    "uvicorn.protocols.http.auto",
    "uvicorn.protocols.http.h11_impl",
    "uvicorn.protocols.websockets.auto",
]
_CONTEXT = multiprocessing.get_context("forkserver")
_CONTEXT.set_forkserver_preload(PRELOAD)


def serve(environ: dict[str, str], port: int, stderr_path: str) -> None:
    """The server process: exactly ``environ``, the repository as working directory, stdout to
    /dev/null, stderr to ``stderr_path``; then uvicorn as the command line above runs it."""
    os.environ.clear()
    os.environ.update(environ)
    os.chdir(ROOT)
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)
    with open(stderr_path, "wb") as err:
        os.dup2(err.fileno(), 2)
    import uvicorn

    uvicorn.run(
        "app.main:create_app",
        factory=True,
        host="127.0.0.1",
        port=port,
        log_level="warning",
        timeout_keep_alive=30,
    )


class ForkedProcess:
    """A live server on ``port`` with environment ``environ``, forked from the forkserver, behind
    ``Popen``'s ``poll``/``send_signal``/``terminate``/``kill``/``wait``; its stderr goes to a
    temporary file (:meth:`stderr_text`)."""

    def __init__(self, port: int, environ: dict[str, str]) -> None:
        fd, path = tempfile.mkstemp(prefix=f"live-server-{port}-", suffix=".stderr")
        os.close(fd)
        self._stderr_path = Path(path)
        self._process = _CONTEXT.Process(
            target=serve,
            args=(environ, port, path),
            name=f"live-server-{port}",
            daemon=True,  # terminated when the test process exits, whatever happens
        )
        self._process.start()
        self.pid = self._process.pid
        self._closed_with: int | None = None  # the exit code, once the handle is closed

    def poll(self) -> int | None:
        """The exit code, or None while the server runs."""
        if self._closed_with is not None:
            return self._closed_with
        return self._process.exitcode

    def send_signal(self, signum: int) -> None:
        if self.poll() is None and self.pid is not None:
            os.kill(self.pid, signum)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)

    def wait(self, timeout: float | None = None) -> int:
        """The exit code; ``subprocess.TimeoutExpired`` when it is still running after
        ``timeout`` s."""
        if self._closed_with is not None:
            return self._closed_with
        self._process.join(timeout)
        code = self._process.exitcode
        if code is None:
            raise subprocess.TimeoutExpired(f"live server pid {self.pid}", timeout or 0.0)
        return code

    def stderr_text(self) -> str:
        try:
            return self._stderr_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""

    def close(self) -> None:
        """Release the handle and remove the stderr file once the process has ended."""
        code = self.poll()
        if code is not None and self._closed_with is None:
            self._process.close()
            self._closed_with = code
            self._stderr_path.unlink(missing_ok=True)
