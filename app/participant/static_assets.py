"""The pages' scripts, styles and images, served from memory.

Starlette's ``StaticFiles`` looks each file up and reads it in the thread pool (four hand-offs
a request); every participant's browser loads them, so here a file is read once and kept with
its headers while its modification time and size stay the same (checked with one ``stat``
per request, so an edited file is served new at once). Responses, ``ETag``/``Last-Modified``
and ``304 Not Modified`` are as ``StaticFiles`` makes them; anything else (a missing file, a
directory, a file over :data:`MAX_CACHED_BYTES`) is left to ``StaticFiles``."""

from __future__ import annotations

import os
import stat
import threading
from dataclasses import dataclass

from starlette.datastructures import Headers
from starlette.responses import FileResponse, Response
from starlette.staticfiles import NotModifiedResponse, StaticFiles
from starlette.types import Scope

MAX_CACHED_BYTES = 1 << 20  # larger files stream from disk as StaticFiles does


@dataclass(frozen=True, slots=True)
class _Cached:
    mtime_ns: int
    size: int
    headers: dict[str, str]
    body: bytes


class CachedStaticFiles(StaticFiles):
    """``StaticFiles`` that keeps small files in memory (see the module docstring)."""

    def __init__(self, *, directory: str | os.PathLike[str]) -> None:
        super().__init__(directory=directory)
        self._cache: dict[str, _Cached] = {}
        self._lock = threading.Lock()
        # StaticFiles checks its directory on the first request, in the thread pool, and
        # every request that arrives meanwhile does too: 500 first visitors at once queued
        # 500 thread hand-offs. The same check, once, here.
        if not os.path.isdir(directory):
            raise RuntimeError(f"StaticFiles directory '{directory}' does not exist.")
        self.config_checked = True

    async def get_response(self, path: str, scope: Scope) -> Response:
        if scope["method"] in ("GET", "HEAD"):
            cached = self._lookup(path)
            if cached is not None:
                headers = Headers(scope=scope)
                if self.is_not_modified(Headers(cached.headers), headers):
                    return NotModifiedResponse(Headers(cached.headers))
                body = b"" if scope["method"] == "HEAD" else cached.body
                return Response(body, headers=cached.headers)
        return await super().get_response(path, scope)

    def _lookup(self, path: str) -> _Cached | None:
        """The cached file at ``path``, read again if it changed; None to leave it to
        ``StaticFiles`` (not a small regular file, or a path it refuses)."""
        try:
            full_path, stat_result = self.lookup_path(path)
        except (OSError, ValueError):
            return None
        if stat_result is None or not stat.S_ISREG(stat_result.st_mode):
            return None
        if stat_result.st_size > MAX_CACHED_BYTES:
            return None
        with self._lock:
            cached = self._cache.get(full_path)
        if (
            cached is not None
            and cached.mtime_ns == stat_result.st_mtime_ns
            and cached.size == stat_result.st_size
        ):
            return cached
        try:
            with open(full_path, "rb") as file:
                body = file.read(MAX_CACHED_BYTES + 1)
        except OSError:
            return None
        if len(body) != stat_result.st_size:  # changed while being read: next time
            return None
        reference = FileResponse(full_path, stat_result=stat_result)
        headers = {
            k.decode("latin-1"): v.decode("latin-1")
            for k, v in reference.raw_headers
            if k != b"accept-ranges"  # a Range request gets the whole (small) file
        }
        cached = _Cached(stat_result.st_mtime_ns, stat_result.st_size, headers, body)
        with self._lock:
            self._cache[full_path] = cached
        return cached
