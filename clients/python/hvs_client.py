#!/usr/bin/env python3
"""hvs_client: a small Python client for the hvs gRPC service (proto/hvs/v1/verifier.proto).

Library
-------
    import hvs_client
    with hvs_client.connect("127.0.0.1:50051", token="secret") as c:
        print(c.health())                       # "SERVING"
        print(c.model_ids())                    # {5}
        rows, problems = hvs_client.read_bop_csv("hypotheses.csv")
        frame = hvs_client.load_bop_frame("/data/lmo", scene_id=2, im_id=3)
        req = hvs_client.verify_request(frame, rows, "000002_000003")
        res = c.verify(req)                     # hvs.v1.VerifyResponse
        out = hvs_client.accepted_rows(res, 2, 3, time_s=0.1)
        hvs_client.write_bop_csv("results.csv", out)

Every call carries a deadline. Failed calls raise grpc.RpcError; `status_text(e)` renders it as
"CODE_NAME: message" (the form `hvs client` prints).

Command line (the same arguments and exit codes as `hvs client`)
----------------------------------------------------------------
    hvs_client.py verify --server HOST:PORT --dataset ROOT --hypotheses H.csv --out results.csv
                         [--token-file F] [--tls-ca F] [--tls-server-name N] [--scene N] [--im-id N]
                         [--search S] [--pixel-stride N] [--clutter-weight W] [--support S] [--deadline-s S]
    hvs_client.py models --server HOST:PORT [--token-file F] [--tls-ca F]
    hvs_client.py health --server HOST:PORT [--service NAME] [--token-file F] [--tls-ca F]

`verify` reads the BOP results CSV (scene_id,im_id,obj_id,score,R,t,time; R row-major, t in mm) the way
`hvs verify` reads it (rows that do not parse are reported and skipped; R is projected onto the nearest
rotation), groups the rows by image, skips rows of models the server does not list (ListModels), sends one
Verify per image (depth and colour files as-is, as CompressedImage) and writes the accepted verifications as
a BOP results CSV formatted like `hvs verify --out` (score = Verification.result_score, time = the call's
wall time per image). Exit codes: 0 all fine; 1 some rows or images had problems; 2 nothing was verified or
a fatal error (bad arguments, unreadable dataset, ListModels failed).

The generated stubs (hvs/v1/*_pb2.py, built into build/python) are found on sys.path, in
$HVS_PYTHON_STUBS, or in ../../build/python next to this file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Sequence, Set, Tuple

import grpc


def _import_stubs():
    """Imports hvs.v1.messages_pb2 and verifier_pb2_grpc, adding the stub folder to sys.path if needed."""
    candidates = [os.environ.get("HVS_PYTHON_STUBS", ""),
                  os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "build", "python")]
    try:
        from hvs.v1 import messages_pb2, verifier_pb2_grpc  # noqa: F401
        return messages_pb2, verifier_pb2_grpc
    except ImportError:
        pass
    for c in candidates:
        if c and os.path.isfile(os.path.join(c, "hvs", "v1", "messages_pb2.py")):
            sys.path.insert(0, os.path.abspath(c))
            from hvs.v1 import messages_pb2, verifier_pb2_grpc
            return messages_pb2, verifier_pb2_grpc
    raise ImportError("hvs_client: cannot find the generated stubs hvs/v1/messages_pb2.py; build the project "
                      "(they go to build/python) and set HVS_PYTHON_STUBS=<build>/python")


pb, pb_grpc = _import_stubs()

SERVICE = "hvs.v1.HypothesisVerifier"
BOP_HEADER = "scene_id,im_id,obj_id,score,R,t,time"
BOP_ROTATION_TOLERANCE = 1e-2  # core/bop.hpp kBopRotationTolerance: what a BOP file's R may deviate
DEPTH_FORMAT = "16UC1; png compressed"
PROG = "hvs_client.py"


# ---- channel and calls ------------------------------------------------------------------------------------

def service_config(max_attempts: int = 5) -> str:
    """round_robin over every address of the target, and gRPC retries of UNAVAILABLE (server/client.cpp)."""
    attempts = min(max(int(max_attempts), 2), 5)
    return json.dumps({
        "loadBalancingConfig": [{"round_robin": {}}],
        "methodConfig": [{
            "name": [{"service": SERVICE}],
            "retryPolicy": {"maxAttempts": attempts, "initialBackoff": "0.05s", "maxBackoff": "0.5s",
                            "backoffMultiplier": 2, "retryableStatusCodes": ["UNAVAILABLE"]},
        }],
    })


def status_text(e: grpc.RpcError) -> str:
    """'CODE_NAME: message' of a failed call."""
    code = e.code() if hasattr(e, "code") else None
    name = code.name if code is not None else "UNKNOWN"
    details = e.details() if hasattr(e, "details") else str(e)
    return f"{name}: {details}"


def read_token_file(path: str) -> str:
    """The first line of the file without trailing CR, spaces or tabs (as `hvs serve --token-file` reads it)."""
    with open(path, "rb") as f:
        text = f.read().decode("utf-8", "replace")
    tok = text.split("\n", 1)[0].rstrip("\r \t")
    if not tok:
        raise ValueError(f"--token-file {path}: the first line (the token) is empty")
    return tok


class HvsClient:
    """A channel to one or more hvs servers and the calls of the service.

    target: "host:port", "ipv4:127.0.0.1:5001,127.0.0.1:5002" or "dns:///name:port" (round_robin over the
    addresses). token: the bearer token (None: none). tls_ca_pem: trusted CA certificates (PEM bytes) for a
    TLS channel (None: plaintext). gRPC drops call credentials on plaintext channels, so there the token goes
    into the `authorization: Bearer <token>` metadata by hand; on TLS it is an access-token call credential.
    """

    def __init__(self, target: str, token: Optional[str] = None, tls_ca_pem: Optional[bytes] = None,
                 tls_server_name: Optional[str] = None, max_attempts: int = 5, max_receive_mb: int = 64,
                 deadline_s: float = 120.0):
        self.target = target
        self.token = token or None
        self.tls = tls_ca_pem is not None
        self.deadline_s = float(deadline_s)
        options = [
            ("grpc.service_config", service_config(max_attempts)),
            ("grpc.enable_retries", 1),
            ("grpc.max_receive_message_length", int(max_receive_mb) << 20),
            ("grpc.max_send_message_length", -1),
        ]
        if self.tls:
            creds = grpc.ssl_channel_credentials(root_certificates=tls_ca_pem)
            if self.token:
                creds = grpc.composite_channel_credentials(creds, grpc.access_token_call_credentials(self.token))
            if tls_server_name:
                options.append(("grpc.ssl_target_name_override", tls_server_name))
            self.channel = grpc.secure_channel(target, creds, options=options)
        else:
            self.channel = grpc.insecure_channel(target, options=options)
        self.stub = pb_grpc.HypothesisVerifierStub(self.channel)
        self._health = self.channel.unary_unary("/grpc.health.v1.Health/Check",
                                                request_serializer=_encode_health_request,
                                                response_deserializer=_decode_health_response)

    # context manager
    def __enter__(self) -> "HvsClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.channel.close()

    def metadata(self, request_id: str = "") -> List[Tuple[str, str]]:
        """Per-call metadata: x-request-id and, on plaintext channels, the bearer token."""
        md = []
        if request_id:
            md.append(("x-request-id", request_id))
        if self.token and not self.tls:
            md.append(("authorization", "Bearer " + self.token))
        return md

    def _timeout(self, timeout_s: Optional[float]) -> float:
        return self.deadline_s if timeout_s is None or timeout_s <= 0 else float(timeout_s)

    def list_models(self, timeout_s: Optional[float] = 30.0) -> "pb.ListModelsResponse":
        return self.stub.ListModels(pb.ListModelsRequest(), timeout=self._timeout(timeout_s),
                                    metadata=self.metadata("models"))

    def model_ids(self, timeout_s: Optional[float] = 30.0) -> Set[int]:
        """The obj_ids of the models the server holds."""
        ids = set()
        for m in self.list_models(timeout_s).models:
            mid = model_id_of(m.class_id)
            if mid is not None:
                ids.add(mid)
        return ids

    def verify(self, request: "pb.VerifyRequest", timeout_s: Optional[float] = None,
               retries: int = 4) -> "pb.VerifyResponse":
        """Verify, retried on UNAVAILABLE beyond gRPC's own retries (a server that went away)."""
        for attempt in range(max(1, retries)):
            try:
                return self.stub.Verify(request, timeout=self._timeout(timeout_s),
                                        metadata=self.metadata(request.request_id))
            except grpc.RpcError as e:
                if e.code() != grpc.StatusCode.UNAVAILABLE or attempt + 1 >= max(1, retries):
                    raise
                time.sleep(0.1 * (1 << attempt))
        raise AssertionError("unreachable")

    def recognize(self, request: "pb.RecognizeRequest", timeout_s: Optional[float] = None,
                  retries: int = 4) -> "pb.RecognizeResponse":
        """Recognize (a frame without hypotheses), retried on UNAVAILABLE beyond gRPC's own retries."""
        for attempt in range(max(1, retries)):
            try:
                return self.stub.Recognize(request, timeout=self._timeout(timeout_s),
                                           metadata=self.metadata(request.request_id))
            except grpc.RpcError as e:
                if e.code() != grpc.StatusCode.UNAVAILABLE or attempt + 1 >= max(1, retries):
                    raise
                time.sleep(0.1 * (1 << attempt))
        raise AssertionError("unreachable")

    def score_pose(self, request: "pb.ScorePoseRequest", timeout_s: Optional[float] = None
                   ) -> "pb.ScorePoseResponse":
        return self.stub.ScorePose(request, timeout=self._timeout(timeout_s),
                                   metadata=self.metadata(request.request_id))

    def health(self, service: str = "", timeout_s: Optional[float] = 10.0) -> str:
        """grpc.health.v1.Health/Check: "SERVING", "NOT_SERVING", "SERVICE_UNKNOWN" or "UNKNOWN"."""
        return self._health(service, timeout=self._timeout(timeout_s), metadata=self.metadata("health"))


def connect(target: str, **kwargs) -> HvsClient:
    """HvsClient(target, **kwargs)."""
    return HvsClient(target, **kwargs)


# grpc.health.v1 by hand (HealthCheckRequest{string service = 1}, HealthCheckResponse{enum status = 1}), so
# that the client needs no generated health stubs.
_HEALTH_STATUS = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _encode_health_request(service: str) -> bytes:
    s = service.encode("utf-8")
    return (b"\x0a" + _varint(len(s)) + s) if s else b""


def _decode_health_response(data: bytes) -> str:
    i, status = 0, 0
    while i < len(data):
        key, i = _read_varint(data, i)
        wire = key & 7
        if wire == 0:
            v, i = _read_varint(data, i)
            if key >> 3 == 1:
                status = v
        elif wire == 2:
            n, i = _read_varint(data, i)
            i += n
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        else:
            break
    return _HEALTH_STATUS.get(status, f"UNKNOWN({status})")


def _read_varint(data: bytes, i: int) -> Tuple[int, int]:
    shift = v = 0
    while i < len(data):
        b = data[i]
        i += 1
        v |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            break
    return v, i


def model_id_of(class_id: str) -> Optional[int]:
    """"7" or "obj_000007" -> 7; None when it is not a model id (server/convert.cpp model_id_of)."""
    d = class_id[4:] if class_id.startswith("obj_") else class_id
    if not d or len(d) > 10 or not all("0" <= c <= "9" for c in d):
        return None
    v = int(d)
    return v if v <= 2**31 - 1 else None


# ---- BOP results CSV --------------------------------------------------------------------------------------

@dataclass
class BopRow:
    """One row of a BOP results CSV. R: 9 row-major numbers; t: 3 numbers in metres (the file has mm)."""
    scene_id: int
    im_id: int
    obj_id: int
    score: float
    R: List[float]
    t: List[float]
    time: float = -1.0
    line: int = 0


_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|inf(?:inity)?|nan)",
                     re.IGNORECASE)
_INT = re.compile(r"-?\d+")


def _parse_double(s: str) -> Optional[float]:
    s = s.strip()
    if s.startswith("+"):
        s = s[1:]
    if not s or not _NUMBER.fullmatch(s):
        return None
    return float(s)


def _parse_numbers(s: str, n: int) -> Tuple[Optional[List[float]], str]:
    toks = s.split()
    out = []
    for tok in toks:
        if len(out) == n:
            return None, f"has more than {n} numbers"
        v = _parse_double(tok)
        if v is None:
            return None, f"'{tok}' is not a number"
        out.append(v)
    if len(out) != n:
        return None, f"has {len(out)} numbers, expected {n}"
    return out, ""


def _parse_row(line: str, line_no: int) -> Tuple[Optional[BopRow], str]:
    f = line.split(",")
    if len(f) != 7:
        return None, f"expected 7 comma-separated fields, got {len(f)}"
    ids = []
    for name, s in zip(("scene_id", "im_id", "obj_id"), f[:3]):
        s = s.strip()
        if not _INT.fullmatch(s) or not -2**31 <= int(s) <= 2**31 - 1:
            return None, f"{name} '{s}' is not an integer"
        if int(s) < 0:
            return None, f"{name} {int(s)} is negative"
        ids.append(int(s))
    score = _parse_double(f[3])
    if score is None:
        return None, f"score '{f[3].strip()}' is not a number"
    if not math.isfinite(score):
        return None, "score is not finite"
    R, problem = _parse_numbers(f[4], 9)
    if R is None:
        return None, "R " + problem
    t, problem = _parse_numbers(f[5], 3)
    if t is None:
        return None, "t " + problem
    tm = _parse_double(f[6])
    if tm is None:
        return None, f"time '{f[6].strip()}' is not a number"
    if not math.isfinite(tm):
        return None, "time is not finite"
    if not all(math.isfinite(v) for v in R):
        return None, "R contains a non-finite number"
    if not all(math.isfinite(v) for v in t):
        return None, "t contains a non-finite number"
    problem = rotation_problem(R, BOP_ROTATION_TOLERANCE)
    if problem:
        return None, "R: " + problem
    return BopRow(ids[0], ids[1], ids[2], score, nearest_rotation(R), [v * 1e-3 for v in t], tm, line_no), ""


def read_bop_csv(path: str) -> Tuple[List[BopRow], List[str]]:
    """The rows of a BOP results CSV and the problems of the rows that were skipped ("path:line: ...").

    As core/bop_csv.cpp: a UTF-8 BOM and blank lines are ignored, the header must be exactly
    scene_id,im_id,obj_id,score,R,t,time, R must be a rotation within 1e-2 and is replaced by the nearest
    rotation, t is converted from mm to m. Raises ValueError for a missing or wrong header.
    """
    with open(path, "rb") as fh:
        text = fh.read().decode("utf-8", "replace")
    if text.startswith("\ufeff"):
        text = text[1:]
    rows, problems, header = [], [], False
    for line_no, raw in enumerate(text.split("\n"), start=1):
        line = raw.strip()
        if not line:
            continue
        if not header:
            if line != BOP_HEADER:
                raise ValueError(f"{path}:{line_no}: expected the header '{BOP_HEADER}', got '{line[:80]}'")
            header = True
            continue
        row, problem = _parse_row(line, line_no)
        if row is None:
            problems.append(f"{path}:{line_no}: {problem}")
        else:
            rows.append(row)
    if not header:
        raise ValueError(f"{path}: empty file (no header '{BOP_HEADER}')")
    return rows, problems


def format_bop_csv(rows: Iterable[BopRow]) -> str:
    """The text core/bop_csv.cpp write_bop_results writes: %.9g score and R, %.10g t [mm], %.6g time."""
    out = [BOP_HEADER + "\n"]
    for r in rows:
        vals = [r.score, r.time] + list(r.R) + list(r.t)
        if r.scene_id < 0 or r.im_id < 0 or r.obj_id < 0:
            raise ValueError("a row has a negative id")
        if not all(math.isfinite(v) for v in vals):
            raise ValueError("a row has a non-finite value")
        out.append("%d,%d,%d,%s,%s,%s,%s\n" % (
            r.scene_id, r.im_id, r.obj_id, "%.9g" % r.score, " ".join("%.9g" % v for v in r.R),
            " ".join("%.10g" % (v * 1e3) for v in r.t), "%.6g" % r.time))
    return "".join(out)


def write_bop_csv(path: str, rows: Iterable[BopRow]) -> None:
    text = format_bop_csv(rows)
    parent = os.path.dirname(path)
    if parent:
        os.makedirs(parent, exist_ok=True)
    with open(path, "w", newline="") as f:
        f.write(text)


# ---- rotations (pure Python, 3x3 row-major lists) ---------------------------------------------------------

def _mul_tn(a: Sequence[float], b: Sequence[float]) -> List[float]:
    """a^T b."""
    return [sum(a[3 * k + i] * b[3 * k + j] for k in range(3)) for i in range(3) for j in range(3)]


def _det(m: Sequence[float]) -> float:
    return (m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
            + m[2] * (m[3] * m[7] - m[4] * m[6]))


def _inv_t(m: Sequence[float]) -> List[float]:
    """(m^-1)^T = cofactor(m) / det(m)."""
    d = _det(m)
    c = [m[4] * m[8] - m[5] * m[7], -(m[3] * m[8] - m[5] * m[6]), m[3] * m[7] - m[4] * m[6],
         -(m[1] * m[8] - m[2] * m[7]), m[0] * m[8] - m[2] * m[6], -(m[0] * m[7] - m[1] * m[6]),
         m[1] * m[5] - m[2] * m[4], -(m[0] * m[5] - m[2] * m[3]), m[0] * m[4] - m[1] * m[3]]
    return [v / d for v in c]


def rotation_problem(R: Sequence[float], tol: float) -> str:
    """'' when R is a rotation within tol (max |R^T R - I| <= tol, det > 0), else the problem (Pose::validate)."""
    rtr = _mul_tn(R, R)
    dev = max(abs(rtr[k] - (1.0 if k in (0, 4, 8) else 0.0)) for k in range(9))
    if not dev <= tol:
        return f"rotation is not orthonormal: max |R^T R - I| = {dev:.6g} exceeds {tol:g}"
    det = _det(R)
    if not det > 0:
        return f"rotation has determinant {det:.6g} (a reflection, not a rotation)"
    return ""


def nearest_rotation(R: Sequence[float]) -> List[float]:
    """The rotation nearest to R (the orthogonal polar factor, = U V^T of the SVD that Pose::orthonormalized
    uses), by Newton's iteration X <- (X + X^-T) / 2; R must be near a rotation (det > 0)."""
    X = [float(v) for v in R]
    for _ in range(50):
        Y = _inv_t(X)
        N = [0.5 * (a + b) for a, b in zip(X, Y)]
        delta = max(abs(a - b) for a, b in zip(N, X))
        X = N
        if delta < 1e-15:
            break
    return X


# ---- frames -----------------------------------------------------------------------------------------------

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(data: bytes) -> Tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk; ValueError when the bytes are not a PNG."""
    if len(data) < 24 or data[:8] != PNG_SIGNATURE or data[12:16] != b"IHDR":
        raise ValueError("not a PNG file (no PNG signature and IHDR chunk)")
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _image_format(data: bytes) -> Optional[str]:
    if data[:8] == PNG_SIGNATURE:
        return "png"
    if data[:3] == b"\xff\xd8\xff":
        return "jpeg"
    return None


_scene_camera_cache: Dict[str, dict] = {}


def read_scene_camera(path: str) -> dict:
    """scene_camera.json, cached per path."""
    if path not in _scene_camera_cache:
        with open(path, "rb") as f:
            doc = json.loads(f.read())
        if not isinstance(doc, dict):
            raise ValueError(f"{path}: expected an object keyed by image id")
        _scene_camera_cache[path] = doc
    return _scene_camera_cache[path]


def load_bop_frame(root: str, scene_id: int, im_id: int, split: str = "test", frame_id: str = "",
                   depth_folder: str = "depth", color: bool = True) -> "pb.Frame":
    """A hvs.v1.Frame of a BOP image: depth/<im>.png and rgb/<im>.{png,jpg} (or gray/) as CompressedImage,
    the camera from scene_camera.json (cam_K, depth_scale; the size from the depth PNG's header).
    depth_folder="depth_before", color=False: the image's before frame. Raises ValueError/OSError with the
    file and the problem."""
    d = os.path.join(root, split, "%06d" % scene_id)
    cam_path = os.path.join(d, "scene_camera.json")
    cams = read_scene_camera(cam_path)
    e = cams.get(str(im_id))
    if e is None:
        for k, v in cams.items():  # keys such as "000003"
            if k.isdigit() and int(k) == im_id:
                e = v
                break
    if e is None:
        raise ValueError(f"{cam_path}: has no entry for image {im_id}")
    what = f"{cam_path}: image {im_id}"
    if not isinstance(e, dict) or "cam_K" not in e:
        raise ValueError(f"{what}: \"cam_K\" is missing")
    K = e["cam_K"]
    if (not isinstance(K, list) or len(K) != 9 or not all(isinstance(v, (int, float)) for v in K)
            or not all(math.isfinite(v) for v in K)):
        raise ValueError(f"{what}: \"cam_K\" must be an array of 9 numbers")
    if abs(K[1]) > 1e-9 or K[3] != 0 or K[6] != 0 or K[7] != 0 or abs(K[8] - 1) > 1e-12:
        raise ValueError(f"{what}: \"cam_K\" must be [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)")
    if not (K[0] > 0 and K[4] > 0):
        raise ValueError(f"{what}: \"cam_K\" focal lengths must be > 0")
    depth_scale = e.get("depth_scale", 1.0)
    if not isinstance(depth_scale, (int, float)) or not math.isfinite(depth_scale) or not depth_scale > 0:
        raise ValueError(f"{what}: \"depth_scale\" must be a number > 0")

    depth_path = os.path.join(d, depth_folder, "%06d.png" % im_id)
    with open(depth_path, "rb") as f:
        depth = f.read()
    try:
        w, h = png_size(depth)
    except ValueError as ex:
        raise ValueError(f"{depth_path}: {ex}") from None
    if isinstance(e.get("width"), int) and isinstance(e.get("height"), int) and (e["width"], e["height"]) != (w, h):
        raise ValueError(f"{depth_path}: depth image is {w}x{h} but the camera says {e['width']}x{e['height']}")

    frame = pb.Frame()
    frame.header.frame_id = frame_id
    ci = frame.camera_info
    ci.width, ci.height = w, h
    ci.distortion_model = "plumb_bob"
    ci.d.extend([0.0] * 5)
    fx, cx, fy, cy = float(K[0]), float(K[2]), float(K[4]), float(K[5])
    ci.k.extend([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0])
    ci.r.extend([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
    ci.p.extend([fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    frame.depth.compressed.format = DEPTH_FORMAT
    frame.depth.compressed.data = depth
    frame.depth_unit_m = float(depth_scale) / 1000.0

    folder = next((os.path.join(d, sub) for sub in ("rgb", "gray") if os.path.isdir(os.path.join(d, sub))), None)
    if folder is not None and color:
        base = os.path.join(folder, "%06d" % im_id)
        color_path = next((base + x for x in (".png", ".jpg", ".jpeg", ".tif") if os.path.isfile(base + x)), None)
        if color_path is None:
            raise ValueError(f"{base}.png: colour image does not exist (no .png or .jpg either)")
        with open(color_path, "rb") as f:
            color = f.read()
        fmt = _image_format(color)
        if fmt is None:
            raise ValueError(f"{color_path}: the service takes PNG or JPEG colour images only")
        if fmt == "png":
            cw, chh = png_size(color)
            if (cw, chh) != (w, h):
                raise ValueError(f"{color_path}: colour image is {cw}x{chh} but the depth image is {w}x{h}")
        frame.color.compressed.format = fmt
        frame.color.compressed.data = color
    return frame


def verify_request(frame: "pb.Frame", rows: Sequence[BopRow], request_id: str, search: str = "",
                   pixel_stride: int = 0, clutter_weight: float = 0.0, support: str = "") -> "pb.VerifyRequest":
    """One Detection3D per row (id "line_<n>"), the pose as `transform` (R row-major, t [m])."""
    req = pb.VerifyRequest(request_id=request_id)
    req.frame.CopyFrom(frame)
    if not req.frame.header.frame_id:
        req.frame.header.frame_id = request_id
    for r in rows:
        det = req.detections.add()
        det.id = "line_%d" % r.line
        res = det.results.add()
        res.hypothesis.class_id = str(r.obj_id)
        res.hypothesis.score = r.score
        res.transform.r.extend(r.R)
        res.transform.t.extend(r.t)
    o = req.options
    o.search, o.pixel_stride, o.clutter_weight, o.support = search, pixel_stride, clutter_weight, support
    return req


def accepted_rows(res: "pb.VerifyResponse", scene_id: int, im_id: int, time_s: float) -> List[BopRow]:
    """The accepted verifications of a response as BOP rows (score = result_score), in the response's order."""
    out = []
    for v in res.verifications:
        if not v.accepted:
            continue
        mid = model_id_of(v.class_id)
        if mid is None or len(v.transform.r) != 9 or len(v.transform.t) != 3:
            continue
        out.append(BopRow(scene_id, im_id, mid, v.result_score, list(v.transform.r), list(v.transform.t), time_s))
    return out


def scene_camera_entry(root: str, scene_id: int, im_id: int, split: str = "test") -> dict:
    """The scene_camera.json entry of an image (keys such as "3" or "000003")."""
    cams = read_scene_camera(os.path.join(root, split, "%06d" % scene_id, "scene_camera.json"))
    for k, v in cams.items():
        if k.isdigit() and int(k) == im_id:
            return v
    return {}


def recognize_request(frame: "pb.Frame", request_id: str, before: Optional["pb.Frame"] = None,
                      world_class_id: str = "", world_to_camera: Optional[Tuple[Sequence[float], Sequence[float]]] = None,
                      class_ids: Sequence[str] = ()) -> "pb.RecognizeRequest":
    """A Recognize request: the frame, its before frame (change detection) or a known world (a model on the
    server) with the camera's pose in it as (R row-major, t [m]), and optionally a subset of the models."""
    req = pb.RecognizeRequest(request_id=request_id)
    req.frame.CopyFrom(frame)
    if not req.frame.header.frame_id:
        req.frame.header.frame_id = request_id
    if before is not None:
        req.before.CopyFrom(before)
    if world_class_id:
        req.world_class_id = world_class_id
    if world_to_camera is not None:
        req.world_to_camera.r.extend(world_to_camera[0])
        req.world_to_camera.t.extend(world_to_camera[1])
    req.options.class_ids.extend(class_ids)
    return req


def recognized_rows(res: "pb.RecognizeResponse", scene_id: int, im_id: int, time_s: float) -> List[BopRow]:
    """The recognised objects of a response as BOP rows (what `hvs recognize --out` writes), in its order."""
    out = []
    for d in res.detections:
        if not d.results:
            continue
        h = d.results[0]
        mid = model_id_of(h.hypothesis.class_id)
        if mid is None or len(h.transform.r) != 9 or len(h.transform.t) != 3:
            continue
        out.append(BopRow(scene_id, im_id, mid, h.hypothesis.score, list(h.transform.r), list(h.transform.t), time_s))
    return out


# ---- command line -----------------------------------------------------------------------------------------

def _err(msg: str) -> None:
    print(f"{PROG}: {msg}", file=sys.stderr, flush=True)


def _client_from_args(a) -> HvsClient:
    token = read_token_file(a.token_file) if a.token_file else None
    ca = None
    if a.tls_ca:
        with open(a.tls_ca, "rb") as f:
            ca = f.read()
    return HvsClient(a.server, token=token, tls_ca_pem=ca, tls_server_name=a.tls_server_name or None,
                     deadline_s=a.deadline_s)


def cmd_verify(a) -> int:
    split_dir = os.path.join(a.dataset, a.split)
    if not os.path.isdir(a.dataset):
        _err(f"{a.dataset}: BOP dataset folder does not exist")
        return 2
    if not os.path.isdir(split_dir):
        _err(f"{split_dir}: split folder '{a.split}' does not exist")
        return 2
    with _client_from_args(a) as client:
        try:
            known = client.model_ids()
        except grpc.RpcError as e:
            _err("ListModels: " + status_text(e))
            return 2
        try:
            rows, problems = read_bop_csv(a.hypotheses)
        except (OSError, ValueError) as e:
            _err(str(e))
            return 2
        for p in problems:
            _err("skipped " + p)
        failures = len(problems)
        images: Dict[Tuple[int, int], List[BopRow]] = {}
        for r in rows:
            if (a.scene is not None and r.scene_id != a.scene) or (a.im_id is not None and r.im_id != a.im_id):
                continue
            if r.obj_id not in known:
                _err(f"{a.hypotheses} line {r.line}: unknown obj_id {r.obj_id}: the server has no such model; skipped")
                failures += 1
                continue
            images.setdefault((r.scene_id, r.im_id), []).append(r)
        if not images:
            _err(f"{a.hypotheses}: no usable hypotheses for the images asked for")
            return 2
        out: List[BopRow] = []
        verified = 0
        for (scene_id, im_id) in sorted(images):
            jrows = images[(scene_id, im_id)]
            fid = "%06d_%06d" % (scene_id, im_id)
            try:
                frame = load_bop_frame(a.dataset, scene_id, im_id, a.split, fid)
            except (OSError, ValueError) as e:
                _err(f"scene {scene_id} image {im_id} skipped: {e}")
                failures += 1
                continue
            req = verify_request(frame, jrows, fid, a.search, a.pixel_stride, a.clutter_weight, a.support)
            t0 = time.monotonic()
            try:
                res = client.verify(req)
            except grpc.RpcError as e:
                _err(f"scene {scene_id} image {im_id}: {status_text(e)}")
                failures += 1
                continue
            dt = time.monotonic() - t0
            verified += 1
            acc = accepted_rows(res, scene_id, im_id, dt)
            out.extend(acc)
            print("scene %d image %d: %d hypotheses, %d accepted, %.3f s (server %.3f s, device %s)" % (
                scene_id, im_id, len(res.verifications), len(acc), dt, res.timing.total_s, res.device), flush=True)
        if a.out:
            try:
                write_bop_csv(a.out, out)
            except (OSError, ValueError) as e:
                _err(f"{a.out}: {e}")
                failures += 1
        _err(f"{verified} of {len(images)} image(s) verified, {len(out)} accepted, {failures} problem(s)")
        return 2 if verified == 0 else (1 if failures else 0)


def cmd_recognize(a) -> int:
    split_dir = os.path.join(a.dataset, a.split)
    if not os.path.isdir(split_dir):
        _err(f"{split_dir}: split folder '{a.split}' does not exist")
        return 2
    images = []  # (scene_id, im_id) with a scene_camera.json entry, as `hvs recognize` selects them
    for name in sorted(os.listdir(split_dir)):
        if not name.isdigit() or (a.scene is not None and int(name) != a.scene):
            continue
        cam_path = os.path.join(split_dir, name, "scene_camera.json")
        if not os.path.isfile(cam_path):
            continue
        for k in read_scene_camera(cam_path):
            if k.isdigit() and (a.im_id is None or int(k) == a.im_id):
                images.append((int(name), int(k)))
    images.sort()
    if not images:
        _err(f"{a.dataset}: no images")
        return 2
    if a.before and len(images) != 1:
        _err(f"--before {a.before} is the before frame of one image, but {len(images)} images are selected")
        return 2
    class_ids = [c for c in a.models.split(",") if c] if a.models else []
    failures, done, out = 0, 0, []
    with _client_from_args(a) as client:
        for scene_id, im_id in images:
            fid = "%06d_%06d" % (scene_id, im_id)
            try:
                frame = load_bop_frame(a.dataset, scene_id, im_id, a.split, fid)
                before = None
                before_png = os.path.join(split_dir, "%06d" % scene_id, "depth_before", "%06d.png" % im_id)
                if a.before:
                    before = load_bop_frame(a.dataset, scene_id, im_id, a.split, fid + "_before", color=False)
                    with open(a.before, "rb") as f:
                        before.depth.compressed.data = f.read()
                elif os.path.isfile(before_png):
                    before = load_bop_frame(a.dataset, scene_id, im_id, a.split, fid + "_before",
                                            depth_folder="depth_before", color=False)
                pose = None
                e = scene_camera_entry(a.dataset, scene_id, im_id, a.split)
                if a.world_class_id and "cam_R_w2c" in e and "cam_t_w2c" in e:
                    pose = ([float(x) for x in e["cam_R_w2c"]], [float(x) / 1000.0 for x in e["cam_t_w2c"]])
            except (OSError, ValueError) as ex:
                _err(f"scene {scene_id} image {im_id} skipped: {ex}")
                failures += 1
                continue
            req = recognize_request(frame, fid, before, a.world_class_id, pose, class_ids)
            t0 = time.monotonic()
            try:
                res = client.recognize(req)
            except grpc.RpcError as ex:
                _err(f"scene {scene_id} image {im_id}: {status_text(ex)}")
                failures += 1
                continue
            dt = time.monotonic() - t0
            done += 1
            rows = recognized_rows(res, scene_id, im_id, dt)
            out.extend(rows)
            print("scene %d image %d: %s, %d segment(s), %d candidate(s), %d object(s) recognized, %.2f s (server "
                  "%.2f s, device %s)" % (scene_id, im_id, res.segmentation, len(res.segments), res.candidates,
                                          len(rows), dt, res.timing.total_s, res.device), flush=True)
    if a.out:
        try:
            write_bop_csv(a.out, out)
        except (OSError, ValueError) as ex:
            _err(f"{a.out}: {ex}")
            failures += 1
    _err(f"{done} of {len(images)} image(s) recognized, {len(out)} object(s), {failures} problem(s)")
    return 2 if done == 0 else (1 if failures else 0)


def cmd_models(a) -> int:
    with _client_from_args(a) as client:
        try:
            res = client.list_models()
        except grpc.RpcError as e:
            _err("models: " + status_text(e))
            return 2
        for m in res.models:
            print(f"{m.class_id} {m.format} {m.bytes} bytes {m.vertices} vertices {m.triangles} triangles "
                  f"{m.sites} sites sha256 {m.sha256}")
        return 0


def cmd_health(a) -> int:
    with _client_from_args(a) as client:
        try:
            st = client.health(a.service)
        except grpc.RpcError as e:
            _err("health: " + status_text(e))
            return 2
        print(f"{a.service or '(server)'}: {st}")
        return 0 if st == "SERVING" else 1


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog=PROG, description="client of the hvs gRPC service")
    sub = p.add_subparsers(dest="action", required=True)

    def common(sp):
        sp.add_argument("--server", required=True, help="gRPC target: host:port, ipv4:a:p,b:q or dns:///name:port")
        sp.add_argument("--token-file", default="", help="file whose first line is the bearer token")
        sp.add_argument("--tls-ca", default="", help="PEM CA to trust: use TLS (default plaintext)")
        sp.add_argument("--tls-server-name", default="", help="name to check in the server certificate")
        sp.add_argument("--deadline-s", type=float, default=120.0, help="deadline of each call [s]")

    v = sub.add_parser("verify", help="verify a BOP hypotheses CSV; write the accepted ones as a BOP CSV")
    common(v)
    v.add_argument("--dataset", required=True, help="BOP dataset root")
    v.add_argument("--split", default="test", help="split folder (default test)")
    v.add_argument("--hypotheses", required=True, help="BOP results CSV (scene_id,im_id,obj_id,score,R,t,time)")
    v.add_argument("--out", default="", help="results CSV of the accepted hypotheses")
    v.add_argument("--scene", type=int, default=None, help="only this scene_id")
    v.add_argument("--im-id", type=int, default=None, help="only this im_id")
    v.add_argument("--search", default="", help="exhaustive (default), greedy, ga or none")
    v.add_argument("--pixel-stride", type=int, default=0, help="score every n-th pixel (default 1)")
    v.add_argument("--clutter-weight", type=float, default=0.0, help="weight of unexplained points (default 0)")
    v.add_argument("--support", default="", help="none, estimate or nx,ny,nz,d")
    v.set_defaults(run=cmd_verify)

    r = sub.add_parser("recognize", help="recognise the objects of every image of a BOP dataset (no hypotheses); "
                                         "write them as a BOP CSV")
    common(r)
    r.add_argument("--dataset", required=True, help="BOP dataset root")
    r.add_argument("--split", default="test", help="split folder (default test)")
    r.add_argument("--out", default="", help="results CSV of the recognised objects")
    r.add_argument("--scene", type=int, default=None, help="only this scene_id")
    r.add_argument("--im-id", type=int, default=None, help="only this im_id")
    r.add_argument("--before", default="", help="depth PNG of the scene before (one image); default depth_before/")
    r.add_argument("--world-class-id", default="", help="a model on the server that is the fixed surroundings")
    r.add_argument("--models", default="", help="only these class ids, comma-separated")
    r.set_defaults(run=cmd_recognize)

    m = sub.add_parser("models", help="list the server's models")
    common(m)
    m.set_defaults(run=cmd_models)

    h = sub.add_parser("health", help="grpc.health.v1 Check (exit 0 when SERVING)")
    common(h)
    h.add_argument("--service", default="", help="service name ('' = the server; hvs.v1.HypothesisVerifier)")
    h.set_defaults(run=cmd_health)

    a = p.parse_args(argv)
    try:
        return a.run(a)
    except (OSError, ValueError) as e:
        _err(str(e))
        return 2


if __name__ == "__main__":
    sys.exit(main())
