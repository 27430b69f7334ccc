"""Domain errors and the one set of handlers: RFC 9457 problem+json for ``/api/*``, a friendly
HTML page (stable error code + the study's contact line) for participant pages."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse, Response
from sqlalchemy.exc import DBAPIError
from sqlalchemy.exc import TimeoutError as SQLAlchemyTimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.security import add_missing

logger = logging.getLogger(__name__)
PROBLEM_JSON = "application/problem+json"


class AppError(Exception):
    """An error a participant or client can be told about; ``slug`` names it stably."""

    status: int = 400
    title: str = "Bad request"
    slug: str = "bad-request"

    def __init__(
        self,
        detail: str,
        *,
        errors: list[dict[str, Any]] | None = None,
        slug: str | None = None,
        title: str | None = None,
    ) -> None:
        super().__init__(detail)
        self.detail = detail
        self.errors = errors or []
        if slug is not None:
            self.slug = slug
        if title is not None:
            self.title = title


class NotFoundError(AppError):
    status, title, slug = 404, "Not found", "not-found"


class ForbiddenError(AppError):
    status, title, slug = 403, "Forbidden", "forbidden"


class ConflictError(AppError):
    status, title, slug = 409, "Conflict", "conflict"


class InvalidResponseError(AppError):
    status, title, slug = 422, "Invalid input", "invalid-response"


class PayloadTooLargeError(AppError):
    status, title, slug = 413, "Request too large", "payload-too-large"


class ServiceBusyError(AppError):
    """A lock or connection wait timed out; nothing was stored, the client should retry."""

    status, title, slug = 503, "Busy", "busy"


BUSY_DETAIL = (
    "The study server is very busy right now. Nothing was lost; this page tries again by "
    "itself in a moment."
)
# SQLSTATEs of PostgreSQL errors that mean "try again": lock_timeout, statement_timeout,
# serialization failure, deadlock, too many connections, server shutting down.
_RETRYABLE_SQLSTATES = frozenset({"55P03", "57014", "40001", "40P01", "53300", "57P01", "57P03"})


def is_contention(exc: BaseException) -> bool:
    """Whether a database error is a lock/timeout/overload a retry can get past."""
    if isinstance(exc, SQLAlchemyTimeoutError):  # no pooled connection in time
        return True
    if not isinstance(exc, DBAPIError):
        return False
    if exc.connection_invalidated:  # the server closed it (restart): the pool makes new ones
        return True
    sqlstate = getattr(exc.orig, "sqlstate", None)
    if sqlstate is not None:
        return sqlstate in _RETRYABLE_SQLSTATES
    message = str(exc.orig).lower()
    return "database is locked" in message or "database is busy" in message


def _is_api(request: Request) -> bool:
    return request.url.path.startswith("/api/")


def _problem(
    request: Request,
    status: int,
    title: str,
    slug: str,
    detail: str,
    errors: list[dict[str, Any]],
    *,
    retry_after: int | None = None,
) -> Response:
    if _is_api(request):
        body: dict[str, Any] = {
            "type": f"/problems/{slug}",
            "title": title,
            "status": status,
            "detail": detail,
            "instance": request.url.path,
        }
        if errors:
            body["errors"] = errors
        return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON)
    contact = request.app.state.contact_for(request)
    html = request.app.state.templates.get_template("errors/error.html").render(
        request=request,
        status=status,
        title=title,
        code=slug.upper().replace("-", "_"),
        detail=detail,
        contact=contact,
        retry_after=retry_after,
    )
    return HTMLResponse(html, status_code=status)


async def _app_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, AppError)
    if exc.status == 503:
        return _busy(request, exc.detail)
    return _problem(request, exc.status, exc.title, exc.slug, exc.detail, exc.errors)


def _busy(request: Request, detail: str) -> Response:
    """503 with ``Retry-After``; the HTML page reloads itself after that many seconds."""
    retry_after = int(getattr(request.app.state.settings, "retry_after_s", 1))
    response = _problem(request, 503, "Busy", "busy", detail, [], retry_after=retry_after)
    response.headers["Retry-After"] = str(retry_after)
    return response


async def _database_error(request: Request, exc: Exception) -> Response:
    """Lock waits and timeouts are 503 (retry); any other database error is a 500."""
    if is_contention(exc):
        logger.warning("busy on %s %s: %s", request.method, request.url.path, exc)
        return _busy(request, BUSY_DETAIL)
    return await _unexpected_error(request, exc)


async def _validation_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestValidationError)
    errors = [
        {
            "field": ".".join(str(p) for p in err.get("loc", ()) if p != "body"),
            "message": err.get("msg", ""),
            "given": err.get("input") if _jsonable(err.get("input")) else repr(err.get("input")),
        }
        for err in exc.errors()
    ]
    detail = "; ".join(f"{e['field'] or 'body'}: {e['message']}" for e in errors)
    return _problem(request, 422, "Invalid input", "invalid-response", detail, errors)


def _jsonable(value: Any) -> bool:
    return value is None or isinstance(value, str | int | float | bool)


async def _http_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, StarletteHTTPException)
    slugs = {404: "not-found", 405: "method-not-allowed", 403: "forbidden"}
    slug = slugs.get(exc.status_code, f"http-{exc.status_code}")
    title = str(exc.detail) if exc.detail else "Error"
    detail = {
        404: f"There is no page at {request.url.path}.",
        405: f"{request.method} is not allowed on {request.url.path}.",
    }.get(exc.status_code, title)
    response = _problem(request, exc.status_code, title, slug, detail, [])
    if exc.headers:
        response.headers.update(exc.headers)
    return response


async def _unexpected_error(request: Request, exc: Exception) -> Response:
    logger.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    response = _problem(
        request,
        500,
        "Internal error",
        "internal-error",
        "Something went wrong on our side. Nothing was saved from this request.",
        [],
    )
    # Starlette sends this from outside the middleware stack: add the headers here
    add_missing(response.headers, request.app.state.settings.hsts_max_age_s)
    return response


def install_error_handlers(app: FastAPI) -> None:
    """Register the one set of handlers on ``app``."""
    app.add_exception_handler(AppError, _app_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(DBAPIError, _database_error)
    app.add_exception_handler(SQLAlchemyTimeoutError, _database_error)
    app.add_exception_handler(Exception, _unexpected_error)


class BodySizeLimit:
    """Refuse request bodies larger than ``max_bytes`` with 413: a declared Content-Length
    before anything is read, a chunked (undeclared) body as soon as it goes over."""

    def __init__(
        self,
        app: ASGIApp,
        max_bytes: int,
        upload_paths: tuple[str, ...] = (),
        upload_max_bytes: int = 0,
    ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.upload_paths = upload_paths  # exact paths allowed ``upload_max_bytes`` (uploads)
        self.upload_max_bytes = upload_max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.max_bytes
        if scope.get("path") in self.upload_paths:
            limit = max(limit, self.upload_max_bytes)
        for name, value in scope.get("headers", []):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = limit + 1
                if declared > limit:
                    await self._reject(scope, receive, send, declared, limit)
                    return
        seen = 0
        too_large = False
        started = False

        async def limited_receive() -> Message:
            nonlocal seen, too_large
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    too_large = True
                    raise PayloadTooLargeError(self._detail(seen, limit))
            return message

        async def checked_send(message: Message) -> None:
            # FastAPI turns any error while it reads a body into "400 error parsing the body";
            # a body that went over the limit is answered 413 whatever the route made of it
            nonlocal started
            if message["type"] == "http.response.start" and too_large:
                started = True
                await self._reject(scope, receive, send, seen, limit)
                return
            if started:
                return  # the rest of the replaced response
            await send(message)

        await self.app(scope, limited_receive, checked_send)

    def _detail(self, size: int, limit: int) -> str:
        return f"the request body has {size} bytes; at most {limit} are accepted"

    async def _reject(
        self, scope: Scope, receive: Receive, send: Send, size: int, limit: int
    ) -> None:
        request = Request(scope, receive)
        exc = PayloadTooLargeError(self._detail(size, limit))
        response = await _app_error(request, exc)
        await response(scope, receive, send)
