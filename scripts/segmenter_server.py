#!/usr/bin/env python3
"""Reference server for partgrasp's segmenter protocol (docs/segmenter-protocol.md).

Wraps any ``predict(points, prompt) -> scores`` function (points: float32 array of shape (N, 3), metres,
world frame, z up; scores: N numbers in [0, 1], higher = more likely on the named part) behind

    POST /v1/segment   {"points": [[x, y, z], ...], "normals": [[...], ...] (optional), "prompts": ["..."]}
                       -> {"scores": [[s, ...], ...]}   one list per prompt, one score per point
    GET  /v1/health    -> {"status": "ok", "model": "<name>"}

Put the official UniPart, Find3D or your own model behind it in a few lines::

    from segmenter_server import serve
    model = load_my_model()
    def predict(points, prompt):
        logits = model(points, prompt)          # (N,)
        return 1.0 / (1.0 + np.exp(-logits))    # scores in [0, 1]
    serve(predict, port=8765, name="my-model")

then run a scenario with ``segmenter = "remote"`` (or ``partgrasp run … --segmenter remote``).
A ``predict`` that takes a third argument receives the normals (or None when the client sent none).

Only the standard library and numpy. ``python3 scripts/segmenter_server.py --example`` serves a toy
``predict`` (points above the cloud's median height) used by partgrasp's conformance test; its
``--misbehave`` modes answer badly on purpose, to test the client's error handling.
"""

import argparse
import inspect
import json
import sys
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np


def _validated(scores, n):
    """The scores as a list of floats, or raise ValueError saying what is wrong."""
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    if s.shape[0] != n:
        raise ValueError(f"predict returned {s.shape[0]} scores for {n} points")
    if not np.all(np.isfinite(s)):
        raise ValueError("predict returned non-finite scores")
    if np.any(s < 0.0) or np.any(s > 1.0):
        raise ValueError("predict returned scores outside [0, 1] (apply a sigmoid to logits)")
    return s.tolist()


def make_handler(predict, name, misbehave=None, delay=0.0):
    takes_normals = len(inspect.signature(predict).parameters) >= 3

    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, fmt, *args):  # quiet: one line per error only
            pass

        def _send(self, status, payload):
            body = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
            self.send_response(status)
            self.send_header("content-type", "application/json")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self):
            if self.path == "/v1/health":
                self._send(200, {"status": "ok", "model": name})
            else:
                self._send(404, {"error": f"no route GET {self.path}"})

        def do_POST(self):
            if self.path != "/v1/segment":
                self._send(404, {"error": f"no route POST {self.path}"})
                return
            try:
                length = int(self.headers.get("content-length", "0"))
                req = json.loads(self.rfile.read(length))
                points = np.asarray(req["points"], dtype=np.float32).reshape(-1, 3)
                normals = req.get("normals")
                if normals is not None:
                    normals = np.asarray(normals, dtype=np.float32).reshape(-1, 3)
                prompts = req["prompts"]
                if not isinstance(prompts, list) or not prompts:
                    raise ValueError("`prompts` must be a non-empty list of strings")
            except (ValueError, KeyError, TypeError) as e:
                self._send(400, {"error": f"bad request: {e}"})
                return
            if delay > 0.0:
                time.sleep(delay)
            n = points.shape[0]
            try:
                scores = []
                for prompt in prompts:
                    out = predict(points, prompt, normals) if takes_normals else predict(points, prompt)
                    scores.append(out if misbehave else _validated(out, n))
            except Exception as e:  # the model failed: tell the client, keep serving
                print(f"segmenter_server: predict failed: {e}", file=sys.stderr)
                self._send(500, {"error": f"predict failed: {e}"})
                return
            if misbehave == "wrong-count":
                scores = [list(np.asarray(s).tolist())[:-1] for s in scores]
            elif misbehave == "nan":  # json.dumps writes NaN, which is not JSON
                scores = [[float("nan")] * n for _ in scores]
            elif misbehave == "out-of-range":
                scores = [[1.5] * n for _ in scores]
            elif misbehave == "not-json":
                self._send(200, b"<html>oops</html>")
                return
            elif misbehave == "error":
                self._send(503, {"error": "model is loading"})
                return
            else:
                scores = [np.asarray(s, dtype=np.float64).tolist() for s in scores]
            self._send(200, {"scores": scores})

    return Handler


def serve(predict, host="127.0.0.1", port=8765, name="custom", misbehave=None, delay=0.0):
    """Serve ``predict`` until interrupted. ``port=0`` picks a free port; the first line printed to
    stdout is ``listening on http://HOST:PORT``."""
    server = ThreadingHTTPServer((host, port), make_handler(predict, name, misbehave, delay))
    print(f"listening on http://{host}:{server.server_address[1]}", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


def example_predict(points, prompt):
    """A toy model for the conformance test: the upper half of the cloud (above its median height)."""
    if points.shape[0] == 0:
        return np.zeros(0)
    return (points[:, 2] > np.median(points[:, 2])).astype(np.float64)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--example", action="store_true", help="serve the toy example predict")
    ap.add_argument(
        "--misbehave",
        choices=["wrong-count", "nan", "out-of-range", "not-json", "error"],
        help="answer badly on purpose (client tests)",
    )
    ap.add_argument("--delay", type=float, default=0.0, help="seconds to wait before answering")
    args = ap.parse_args()
    if not args.example:
        ap.error("import this module and call serve(predict), or pass --example")
    serve(example_predict, args.host, args.port, "example", args.misbehave, args.delay)


if __name__ == "__main__":
    main()
