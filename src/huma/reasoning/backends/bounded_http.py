"""One HTTP POST that a slow or hostile server cannot stretch, and URLs that are safe to print.

``post`` returns the body of the answer to one request, within these limits:

- a wall-clock deadline for the whole exchange (connect, TLS, headers, body). When it passes,
  the connection's socket is shut down, which ends a blocked read at once; a server that drips
  one byte at a time gains nothing;
- a per-read timeout (``timeout_s``), which reports a server that sends nothing at all;
- a cap on the size of the answer: a larger ``Content-Length`` is refused before the body is
  read, and a body without one is read no further than the cap;
- no redirects: a 3xx answer is an ``urllib.error.HTTPError``, so the request, and the
  ``Authorization`` header in it, goes to ``url`` and nowhere else.

Proxies from the environment (``https_proxy``, ...) are used as ``urllib`` uses them.

``redact_credentials`` replaces the ``user:password@`` of every URL in a text with ``***@``.
"""

from __future__ import annotations

import http.client
import re
import socket
import threading
import time
import urllib.request
from collections.abc import Callable


class DeadlinePassed(Exception):
    """The exchange did not finish before its deadline."""


class AnswerTooLarge(Exception):
    """The answer is larger than the cap; the message gives the sizes."""


_USERINFO = re.compile(r"(?<=://)[^/@\s]+@")


def redact_credentials(text: str) -> str:
    """``text`` with the ``user:password@`` part of every URL in it replaced by ``***@``."""
    return _USERINFO.sub("***@", text)


class _Watchdog:
    """Shuts down the sockets of one exchange when its deadline passes.

    It keeps a duplicate of each socket's descriptor: ``shutdown`` acts on the connection, so the
    duplicate stops it even after TLS has wrapped (and detached) the original socket object.
    """

    def __init__(self, seconds: float):
        self.expired = False
        self._sockets: list[socket.socket] = []
        self._lock = threading.Lock()
        self._timer = threading.Timer(seconds, self._expire)
        self._timer.daemon = True

    def __enter__(self) -> _Watchdog:
        self._timer.start()
        return self

    def __exit__(self, *exc) -> None:
        self._timer.cancel()
        with self._lock:
            for sock in self._sockets:
                sock.close()

    def watch(self, sock: socket.socket) -> None:
        with self._lock:
            self._sockets.append(sock.dup())
            if self.expired:
                _shut(self._sockets[-1])

    def _expire(self) -> None:
        with self._lock:
            self.expired = True
            for sock in self._sockets:
                _shut(sock)


def _shut(sock: socket.socket) -> None:
    try:
        sock.shutdown(socket.SHUT_RDWR)
    except OSError:  # the other side already closed it
        pass


class _WatchedHTTPConnection(http.client.HTTPConnection):
    watchdog: _Watchdog

    def connect(self) -> None:
        super().connect()
        self.watchdog.watch(self.sock)


class _WatchedHTTPSConnection(http.client.HTTPSConnection, _WatchedHTTPConnection):
    """``HTTPSConnection.connect`` runs the watched plain ``connect`` first: the TLS handshake is watched too."""


class _WatchedHandler(urllib.request.AbstractHTTPHandler):
    """urllib's HTTP and HTTPS handler, with every connection reporting its socket to ``watchdog``."""

    http_request = https_request = urllib.request.AbstractHTTPHandler.do_request_

    def __init__(self, watchdog: _Watchdog):
        super().__init__()
        self.watchdog = watchdog

    def _connection(self, cls: type) -> Callable[..., http.client.HTTPConnection]:
        def make(*args, **kwargs):
            conn = cls(*args, **kwargs)
            conn.watchdog = self.watchdog
            return conn

        return make

    def http_open(self, req):
        return self.do_open(self._connection(_WatchedHTTPConnection), req)

    def https_open(self, req):
        return self.do_open(self._connection(_WatchedHTTPSConnection), req)


def _opener(watchdog: _Watchdog) -> urllib.request.OpenerDirector:
    """urllib's opener for http(s) without a redirect handler: a 3xx answer raises ``HTTPError``."""
    opener = urllib.request.OpenerDirector()
    for handler in (urllib.request.ProxyHandler(), _WatchedHandler(watchdog),
                    urllib.request.HTTPDefaultErrorHandler(), urllib.request.HTTPErrorProcessor()):
        opener.add_handler(handler)
    return opener


def _read_capped(resp, max_bytes: int) -> bytes:
    length = resp.headers.get("Content-Length", "")
    if length.isdigit() and int(length) > max_bytes:
        raise AnswerTooLarge(f"answer of {int(length)} bytes is over the {max_bytes}-byte cap")
    body = resp.read(max_bytes + 1)
    if len(body) > max_bytes:
        raise AnswerTooLarge(f"answer is over the {max_bytes}-byte cap")
    return body


def post(url: str, data: bytes, headers: dict[str, str], timeout_s: float, deadline: float,
         max_bytes: int) -> bytes:
    """POST ``data`` to ``url`` and return the answer's body; ``deadline`` is a ``time.monotonic()`` time.

    Raises ``DeadlinePassed`` or ``AnswerTooLarge``, else what ``urllib`` raises (``HTTPError``
    for any status other than 2xx, ``URLError``, ``TimeoutError`` after ``timeout_s`` of silence).
    """
    remaining = deadline - time.monotonic()
    if remaining <= 0:
        raise DeadlinePassed
    req = urllib.request.Request(url, data=data, headers=headers, method="POST")
    with _Watchdog(remaining) as watchdog:
        try:
            with _opener(watchdog).open(req, timeout=min(timeout_s, remaining)) as resp:
                body = _read_capped(resp, max_bytes)
        except Exception:
            if watchdog.expired:
                raise DeadlinePassed from None
            raise
        if watchdog.expired:  # a shut-down socket can also read as a clean end of the body
            raise DeadlinePassed
    return body
