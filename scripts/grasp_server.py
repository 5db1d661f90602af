#!/usr/bin/env python3
"""Reference server for partgrasp's grasp protocol, version 1 (docs/grasp-protocol.md).

Wraps any ``generate(request) -> list of grasps`` function behind

    POST /v1/grasps   the observed cloud, the mask, the camera and its depth, the robot and its gripper
                      -> {"generator": "<name>", "grasps": [{"pose": [...], "width": w, "score": s}, ...]}
    GET  /v1/health   -> {"status": "ok", "protocol": 1, "generator": "<name>"}

``request`` is a dict with numpy arrays where the protocol has arrays: ``points`` (N, 3) float64 and
``mask`` (N,) bool (world frame, metres, z up), ``viewpoint`` (3,), ``table_height``, ``seed``,
``robot``, ``gripper`` (``{"kind": "parallel_jaw", "max_width": m}`` or ``{"kind": "dexterous",
"joint_names": [...], "preshapes": [...]}``), ``pass`` (``"first"`` or ``"fallback"``) and ``view``
(``None`` or ``{"world_from_camera": (7,), "intrinsics": {...}, "depth": (H, W) float32}``). Each grasp
is a dict: ``pose`` = world_from_tcp as [x, y, z, qx, qy, qz, qw] (the TCP's z axis is the approach, a
parallel jaw closes along its y axis), ``width`` (m), ``score`` (higher first), and for a hand ``hand``
= {"preshape", "open", "grasp", "closed" (full joint vectors in ``joint_names`` order), "approach"}.

Put GraspNet, Contact-GraspNet or DexGraspNet 2.0 behind it in a few lines::

    from grasp_server import serve
    net = load_my_network()
    def generate(req):
        poses, widths, scores = net(req["points"][req["mask"]])
        return [{"pose": p, "width": w, "score": s} for p, w, s in zip(poses, widths, scores)]
    serve(generate, port=8766, name="my-graspnet")

then run a scenario with ``grasp = "remote"`` (or ``partgrasp run … --grasp remote``).

Only the standard library and numpy. ``python3 scripts/grasp_server.py --example`` serves a toy
parallel-jaw generator (a top-down grasp across the masked points' principal axis, at their centroid)
used by partgrasp's conformance test; it proposes nothing for a hand.
"""

import argparse
import base64
import json
import math
import sys
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np

PROTOCOL = 1


def _decode(req):
    """The request with arrays as numpy arrays; raises ValueError saying what is wrong."""
    if req.get("version") != PROTOCOL:
        raise LookupError(f"protocol version {req.get('version')}, this server speaks {PROTOCOL}")
    points = np.asarray(req["points"], dtype=np.float64).reshape(-1, 3)
    mask = np.asarray(req["mask"], dtype=bool).reshape(-1)
    if mask.shape[0] != points.shape[0]:
        raise ValueError(f"{mask.shape[0]} mask entries for {points.shape[0]} points")
    if not np.all(np.isfinite(points)):
        raise ValueError("points must be finite")
    view = req.get("view")
    if view is not None:
        k = view["intrinsics"]
        depth = np.frombuffer(base64.b64decode(view["depth_f32le_base64"]), dtype="<f4")
        if depth.shape[0] != k["width"] * k["height"]:
            raise ValueError(f"{depth.shape[0]} depth values for a {k['width']} x {k['height']} image")
        view = {
            "world_from_camera": np.asarray(view["world_from_camera"], dtype=np.float64),
            "intrinsics": k,
            "depth": depth.reshape(k["height"], k["width"]),
        }
    return {
        "robot": req["robot"],
        "gripper": req["gripper"],
        "pass": req["pass"],
        "points": points,
        "mask": mask,
        "viewpoint": np.asarray(req["viewpoint"], dtype=np.float64),
        "table_height": float(req["table_height"]),
        "seed": int(req["seed"]),
        "view": view,
    }


def _validated(grasps, gripper):
    """The grasps as JSON-ready dicts, or raise ValueError saying what is wrong."""
    out = []
    for i, g in enumerate(grasps):
        pose = np.asarray(g["pose"], dtype=np.float64).reshape(-1)
        if pose.shape[0] != 7 or not np.all(np.isfinite(pose)):
            raise ValueError(f"grasp {i}: pose must be 7 finite numbers")
        if abs(np.linalg.norm(pose[3:]) - 1.0) > 1e-3:
            raise ValueError(f"grasp {i}: the pose's quaternion is not unit")
        item = {"pose": pose.tolist(), "width": float(g.get("width", 0.0)), "score": float(g["score"])}
        if gripper["kind"] == "parallel_jaw" and not 0.0 <= item["width"] <= gripper["max_width"]:
            raise ValueError(f"grasp {i}: width {item['width']} outside [0, {gripper['max_width']}]")
        if "hand" in g:
            item["hand"] = g["hand"]
        out.append(item)
    return out


def make_handler(generate, name):
    class Handler(BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, fmt, *args):  # quiet
            pass

        def _send(self, status, payload):
            body = json.dumps(payload).encode()
            self.send_response(status)
            self.send_header("content-type", "application/json")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self):
            if self.path == "/v1/health":
                self._send(200, {"status": "ok", "protocol": PROTOCOL, "generator": name})
            else:
                self._send(404, {"error": f"no route GET {self.path}"})

        def do_POST(self):
            if self.path != "/v1/grasps":
                self._send(404, {"error": f"no route POST {self.path}"})
                return
            try:
                length = int(self.headers.get("content-length", "0"))
                req = _decode(json.loads(self.rfile.read(length)))
            except LookupError as e:
                self._send(422, {"error": str(e)})
                return
            except (ValueError, KeyError, TypeError) as e:
                self._send(400, {"error": f"bad request: {e}"})
                return
            try:
                grasps = _validated(generate(req), req["gripper"])
            except Exception as e:  # the generator failed: tell the client, keep serving
                print(f"grasp_server: generate failed: {e}", file=sys.stderr)
                self._send(500, {"error": f"generate failed: {e}"})
                return
            self._send(200, {"generator": name, "grasps": grasps})

    return Handler


def serve(generate, host="127.0.0.1", port=8766, name="custom"):
    """Serve ``generate`` until interrupted. ``port=0`` picks a free port; the first line printed to
    stdout is ``listening on http://HOST:PORT``."""
    server = ThreadingHTTPServer((host, port), make_handler(generate, name))
    print(f"listening on http://{host}:{server.server_address[1]}", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()


def _quaternion(r):
    """[qx, qy, qz, qw] of a rotation matrix (columns: the TCP's x, y, z axes in the world)."""
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    q = np.array([x, y, z, w])
    return (q / np.linalg.norm(q)).tolist()


def example_generate(req):
    """A toy parallel-jaw generator: top-down at the masked points' centroid, closing across their
    principal horizontal axis, as wide as the points are across it plus 2 cm. Nothing for a hand."""
    gripper = req["gripper"]
    part = req["points"][req["mask"]]
    if gripper["kind"] != "parallel_jaw" or part.shape[0] < 4 or req["pass"] != "first":
        return []
    centre = part.mean(axis=0)
    xy = part[:, :2] - centre[:2]
    _, vectors = np.linalg.eigh(xy.T @ xy)
    major = np.append(vectors[:, 1], 0.0)
    closing = np.array([-major[1], major[0], 0.0])  # across the part
    approach = np.array([0.0, 0.0, -1.0])  # TCP z: down
    x_axis = np.cross(closing, approach)
    rotation = np.column_stack([x_axis, closing, approach])
    across = np.abs((part - centre) @ closing).max() * 2.0
    width = float(min(gripper["max_width"], across + 0.02))
    top = part[:, 2].max()
    position = [float(centre[0]), float(centre[1]), float(min(centre[2], top - 0.01))]
    return [{"pose": position + _quaternion(rotation), "width": width, "score": 1.0}]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8766)
    ap.add_argument("--example", action="store_true", help="serve the toy example generator")
    args = ap.parse_args()
    if not args.example:
        ap.error("import this module and call serve(generate), or pass --example")
    serve(example_generate, args.host, args.port, "example")


if __name__ == "__main__":
    main()
