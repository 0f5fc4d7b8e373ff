"""A real OpenAI-compatible HTTP server on 127.0.0.1 that always answers one fixed plan (tests only)."""

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer


def serve_plans(content: str, port: int = 0) -> ThreadingHTTPServer:
    """Start serving ``content`` as every chat completion; ``server.shutdown()`` and
    ``server.server_close()`` stop it (``port`` 0: any free port)."""
    answer = json.dumps({"choices": [{"message": {"content": content}}],
                         "usage": {"prompt_tokens": 50, "completion_tokens": 8}}).encode()

    class Handler(BaseHTTPRequestHandler):
        def do_POST(self):
            self.rfile.read(int(self.headers["Content-Length"]))
            self.send_response(200)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(answer)))
            self.end_headers()
            self.wfile.write(answer)

        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", port), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server
