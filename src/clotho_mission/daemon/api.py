"""The daemon's HTTP API (stdlib ThreadingHTTPServer): token on every request, loopback by default.

    POST /plan    a fleet plan or this vehicle's part (JSON body)   -> 202 {status}
    POST /start   {"t0_utc": "2026-12-14T22:30:00Z"}                -> 200 {status}
    POST /abort                                                     -> 200 {status}
    GET  /status                                                    -> 200 {status}

Every request must carry ``Authorization: Bearer <token>`` (the token of ``api.token_file``),
compared in constant time (:func:`hmac.compare_digest`); without it: 401 and nothing else is
read. A refused request gets 409 (not now: the lifecycle's reason) or 400 (bad body), always as
``{"error": "..."}``. Bodies over :data:`MAX_BODY_BYTES` are refused (413).
"""

from __future__ import annotations

import hmac
import json
import logging
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from clotho_mission.daemon.config import bind_is_loopback
from clotho_mission.daemon.service import Daemon, Refused

LOG = logging.getLogger("clotho_mission.daemon")

#: a fleet plan of ten aircraft is about 3 MB; a vehicle's part far less
MAX_BODY_BYTES = 32 * 1024 * 1024


def make_handler(daemon: Daemon, token: str) -> type[BaseHTTPRequestHandler]:
    expected = f"Bearer {token}".encode()

    class Handler(BaseHTTPRequestHandler):
        server_version = "clotho-mission-daemon"
        sys_version = ""

        def log_message(self, format: str, *args: Any) -> None:
            LOG.info("api: %s %s", self.address_string(), format % args)

        def _reply(self, code: int, body: dict[str, Any]) -> None:
            data = (json.dumps(body) + "\n").encode()
            self.send_response(code)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            if code == 401:
                self.send_header("WWW-Authenticate", 'Bearer realm="clotho-mission"')
            self.end_headers()
            self.wfile.write(data)

        def _authorised(self) -> bool:
            given = self.headers.get("Authorization", "").encode()
            if hmac.compare_digest(given, expected):
                return True
            self._reply(401, {"error": "a valid bearer token is required"})
            return False

        def _body(self) -> bytes | None:
            try:
                length = int(self.headers.get("Content-Length", "0"))
            except ValueError:
                length = -1
            if length < 0 or length > MAX_BODY_BYTES:
                self._reply(413 if length > 0 else 400, {"error": "bad or too large body"})
                return None
            return self.rfile.read(length) if length else b""

        def do_GET(self) -> None:
            if not self._authorised():
                return
            if self.path.split("?")[0] != "/status":
                self._reply(404, {"error": f"no GET {self.path}; GET /status"})
                return
            self._reply(200, daemon.status_dict())

        def do_POST(self) -> None:
            if not self._authorised():
                return
            route = self.path.split("?")[0]
            if route not in ("/plan", "/start", "/abort"):
                self._reply(404, {"error": f"no POST {self.path}; /plan, /start or /abort"})
                return
            body = self._body()
            if body is None:
                return
            try:
                if route == "/plan":
                    daemon.post_plan(body, "POST /plan")
                    self._reply(202, daemon.status_dict())
                    return
                if route == "/start":
                    try:
                        request = json.loads(body or b"{}")
                    except ValueError as exc:
                        raise Refused(f"expected a JSON body with t0_utc: {exc}", 400) from None
                    if not isinstance(request, dict):
                        raise Refused('expected {"t0_utc": "..."}', 400)
                    daemon.start(request.get("t0_utc"))
                else:
                    daemon.abort()
            except Refused as exc:
                self._reply(exc.http_status, {"error": exc.reason, "status": daemon.status_dict()})
                return
            self._reply(200, daemon.status_dict())

        do_PUT = do_DELETE = do_PATCH = do_POST  # routed, so they get 401 / 404 alike

    return Handler


class ApiServer:
    """The API served from its own thread; ``address`` is where it listens (port 0: any free)."""

    def __init__(self, daemon: Daemon, bind: str, port: int, token: str):
        if not bind_is_loopback(bind):
            LOG.warning(
                "WARNING: the API listens on %s, beyond this computer: anyone on that network "
                "who has the token can start and abort the flight; bind 127.0.0.1 unless you "
                "mean it",
                bind,
            )
        self.httpd = ThreadingHTTPServer((bind, port), make_handler(daemon, token))
        self.httpd.daemon_threads = True
        self.address = self.httpd.server_address[:2]
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    def start(self) -> ApiServer:
        self._thread.start()
        return self

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    def __enter__(self) -> ApiServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
