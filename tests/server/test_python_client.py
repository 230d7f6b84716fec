#!/usr/bin/env python3
"""End-to-end test of the Python client (clients/python/hvs_client.py) against real `hvs serve` processes.

Environment:
  HVS_CLI           the hvs binary (build/app/hvs)
  HVS_PYTHON_STUBS  the generated Python stubs (build/python: hvs/v1/*_pb2.py, grpc_std/grpc/{health,reflection})
  HVS_SHARED_DATA   third-party data (bop_lmo_sample/ in it; read only)
  HVS_SOURCE_DIR    the source tree (clients/python/hvs_client.py, assets/demo)
  HVS_TEST_BACKEND  optional: the --backend of every server and of `hvs verify` (default gpu)

It starts its own servers on 127.0.0.1 port 0 (the port comes from --port-file) in a temporary folder: the
LM-O sample's models, the demo's models, the LM-O models behind a bearer token, and (when openssl is
installed) the LM-O models over TLS with a token. It checks health and reflection, that the Python client and
the C++ `hvs client verify` write the results CSV `hvs verify` writes (all columns but time; the exit codes
too), that a malformed request gets INVALID_ARGUMENT naming the field and the server keeps serving, the
token (UNAUTHENTICATED without it or with a wrong one), and that every server exits 0 on SIGTERM.
Exit status 0 when everything passed.
"""

import importlib.util
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest


def _env(name):
    v = os.environ.get(name, "")
    if not v:
        sys.exit(f"test_python_client: set {name} (see the docstring)")
    return os.path.abspath(v)


CLI = _env("HVS_CLI")
STUBS = _env("HVS_PYTHON_STUBS")
SHARED = _env("HVS_SHARED_DATA")
SOURCE = _env("HVS_SOURCE_DIR")
BACKEND = os.environ.get("HVS_TEST_BACKEND", "gpu")

LMO = os.path.join(SHARED, "bop_lmo_sample")
LMO_CSV = os.path.join(LMO, "test", "000002", "gt_rows_from_bop_toolkit_im3.csv")
DEMO = os.path.join(SOURCE, "assets", "demo")
DEMO_CSV = os.path.join(DEMO, "hypotheses.csv")
CLIENT_PY = os.path.join(SOURCE, "clients", "python", "hvs_client.py")
SERVICE = "hvs.v1.HypothesisVerifier"

sys.dont_write_bytecode = True  # no __pycache__ in the source tree (clients/python) or the build's stubs
sys.path.insert(0, STUBS)
sys.path.insert(0, os.path.dirname(CLIENT_PY))
import grpc  # noqa: E402
from google.protobuf import descriptor_pb2  # noqa: E402

import hvs_client  # noqa: E402


def _load(name, path):
    """A generated module by file path (the installed grpc package shadows grpc.health / grpc.reflection)."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


health_pb2 = _load("hvs_test_health_pb2", os.path.join(STUBS, "grpc_std", "grpc", "health", "v1", "health_pb2.py"))
reflection_pb2 = _load("hvs_test_reflection_pb2",
                       os.path.join(STUBS, "grpc_std", "grpc", "reflection", "v1alpha", "reflection_pb2.py"))

TMP = tempfile.mkdtemp(prefix="hvs_pyclient_")
TOKEN = "s3cret-token-for-the-python-test"


class Server:
    """One `hvs serve` on 127.0.0.1:0; its stdout/stderr and access log go to files in TMP/<name>."""

    def __init__(self, name, models, extra=()):
        self.name = name
        self.dir = os.path.join(TMP, "servers", name)
        os.makedirs(self.dir)
        self.port_file = os.path.join(self.dir, "port")
        self.err_path = os.path.join(self.dir, "stderr")
        self.err = open(self.err_path, "wb")
        cmd = [CLI, "serve", "--listen", "127.0.0.1:0", "--port-file", self.port_file, "--models", models,
               "--backend", BACKEND, "--access-log", os.path.join(self.dir, "access.log"), *extra]
        self.proc = subprocess.Popen(cmd, stdout=self.err, stderr=subprocess.STDOUT)
        self.port = None
        self.rc = None

    def wait_ready(self, timeout=30.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if os.path.exists(self.port_file):
                with open(self.port_file) as f:
                    text = f.read().strip()
                if text:
                    self.port = int(text)
                    return
            if self.proc.poll() is not None:
                raise RuntimeError(f"hvs serve ({self.name}) exited with {self.proc.returncode}:\n{self.log()}")
            time.sleep(0.05)
        raise RuntimeError(f"hvs serve ({self.name}) wrote no port file in {timeout} s:\n{self.log()}")

    @property
    def target(self):
        return f"127.0.0.1:{self.port}"

    def log(self):
        if not self.err.closed:
            self.err.flush()
        with open(self.err_path, "rb") as f:
            return f.read().decode("utf-8", "replace")[-4000:]

    def terminate(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)

    def stop(self, timeout=40.0):
        """SIGTERM, then the exit status (None when it had to be killed)."""
        if self.proc.poll() is None:
            self.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                self.rc = None
                self.err.close()
                return None
        self.rc = self.proc.returncode
        self.err.close()
        return self.rc


SERVERS = {}
REF = {}  # dataset name -> (rc, csv path) of `hvs verify`


def run(cmd, timeout=60):
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout)
    return p.returncode, p.stdout.decode("utf-8", "replace"), p.stderr.decode("utf-8", "replace")


def make_tls_cert():
    """A self-signed certificate for 127.0.0.1/localhost, or None without openssl."""
    if not shutil.which("openssl"):
        return None
    d = os.path.join(TMP, "tls")
    os.makedirs(d)
    cert, key = os.path.join(d, "cert.pem"), os.path.join(d, "key.pem")
    rc, _, err = run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
                      "-nodes", "-keyout", key, "-out", cert, "-days", "2", "-subj", "/CN=localhost",
                      "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1"], timeout=30)
    if rc != 0:
        print("openssl failed; the TLS test is skipped:\n" + err, file=sys.stderr)
        return None
    return cert, key


def start_servers():
    for p in (CLI, LMO_CSV, DEMO_CSV, CLIENT_PY):
        if not os.path.exists(p):
            raise RuntimeError(f"{p} does not exist")
    # Copies of the model folders: the servers store uploads there, and the shared data is read only.
    lmo_models = os.path.join(TMP, "lmo_models")
    shutil.copytree(os.path.join(LMO, "models"), lmo_models)
    demo_models = os.path.join(TMP, "demo_models")
    shutil.copytree(os.path.join(DEMO, "models"), demo_models)
    token_file = os.path.join(TMP, "token.txt")
    with open(token_file, "w") as f:
        f.write(TOKEN + "\n")
    tls = make_tls_cert()
    # All servers start at once; the reference runs while they come up.
    SERVERS["lmo"] = Server("lmo", lmo_models)
    SERVERS["demo"] = Server("demo", demo_models)
    SERVERS["token"] = Server("token", lmo_models, ["--token-file", token_file])
    if tls:
        SERVERS["tls"] = Server("tls", lmo_models, ["--token-file", token_file, "--tls-cert", tls[0],
                                                    "--tls-key", tls[1]])
        SERVERS["tls"].cert = tls[0]
    for name, root, csv in (("lmo", LMO, LMO_CSV), ("demo", DEMO, DEMO_CSV)):
        out = os.path.join(TMP, f"{name}_hvs_verify.csv")
        rc, so, se = run([CLI, "verify", "--dataset", root, "--hypotheses", csv, "--out", out, "--no-progress",
                          "--backend", BACKEND])
        if rc not in (0, 1) or not os.path.exists(out):
            raise RuntimeError(f"hvs verify on {name} failed ({rc}):\n{so}\n{se}")
        REF[name] = (rc, out)
    for s in SERVERS.values():
        s.wait_ready()


# ---- helpers ----------------------------------------------------------------------------------------------

def read_csv_rows(path):
    with open(path) as f:
        lines = [ln.rstrip("\n") for ln in f if ln.strip()]
    assert lines and lines[0] == hvs_client.BOP_HEADER, f"{path}: bad header {lines[:1]}"
    rows = []
    for ln in lines[1:]:
        f = ln.split(",")
        assert len(f) == 7, f"{path}: {ln!r}"
        rows.append(f)
    return rows


def compare_results(test, expected_path, actual_path, exact_text=False):
    """Every column but time: ids exactly, score/R/t numerically (or as text when exact_text)."""
    exp, act = read_csv_rows(expected_path), read_csv_rows(actual_path)
    test.assertEqual(len(exp), len(act), f"{actual_path} has {len(act)} rows, {expected_path} {len(exp)}")
    for i, (e, a) in enumerate(zip(exp, act)):
        where = f"row {i + 1}: {','.join(a[:6])} vs {','.join(e[:6])}"
        test.assertEqual(e[:3], a[:3], where)
        if exact_text:
            test.assertEqual(e[3:6], a[3:6], where)
        test.assertAlmostEqual(float(e[3]), float(a[3]), delta=1e-7, msg=where)
        er, ar = [float(x) for x in e[4].split()], [float(x) for x in a[4].split()]
        et, at = [float(x) for x in e[5].split()], [float(x) for x in a[5].split()]
        test.assertEqual((len(er), len(et)), (9, 3), where)
        test.assertEqual((len(ar), len(at)), (9, 3), where)
        for x, y in zip(er, ar):
            test.assertAlmostEqual(x, y, delta=1e-8, msg=where)  # %.9g of entries in [-1, 1]
        for x, y in zip(et, at):
            test.assertAlmostEqual(x, y, delta=1e-6, msg=where)  # mm
        test.assertTrue(math.isfinite(float(a[6])) and float(a[6]) >= 0, where)
    return act


def rpc_error(fn, *args, **kwargs):
    try:
        fn(*args, **kwargs)
    except grpc.RpcError as e:
        return e
    raise AssertionError("the call succeeded; an error was expected")


def health_check(channel, service):
    check = channel.unary_unary("/grpc.health.v1.Health/Check",
                                request_serializer=health_pb2.HealthCheckRequest.SerializeToString,
                                response_deserializer=health_pb2.HealthCheckResponse.FromString)
    return check(health_pb2.HealthCheckRequest(service=service), timeout=10)


def lmo_request():
    rows, problems = hvs_client.read_bop_csv(LMO_CSV)
    assert not problems, problems
    rows = [r for r in rows if r.obj_id == 5]
    frame = hvs_client.load_bop_frame(LMO, 2, 3, frame_id="000002_000003")
    return hvs_client.verify_request(frame, rows, "000002_000003")


# ---- the checks -------------------------------------------------------------------------------------------

class HealthAndReflection(unittest.TestCase):
    def test_health_serving(self):
        with grpc.insecure_channel(SERVERS["lmo"].target) as ch:
            for service in ("", SERVICE):
                res = health_check(ch, service)
                self.assertEqual(res.status, health_pb2.HealthCheckResponse.SERVING, repr(service))
        with hvs_client.connect(SERVERS["lmo"].target) as c:  # the client's own health codec
            self.assertEqual(c.health(""), "SERVING")
            self.assertEqual(c.health(SERVICE), "SERVING")
        rc, so, se = run([sys.executable, CLIENT_PY, "health", "--server", SERVERS["lmo"].target,
                          "--service", SERVICE])
        self.assertEqual(rc, 0, so + se)
        self.assertIn("SERVING", so)

    def reflection(self, requests):
        with grpc.insecure_channel(SERVERS["lmo"].target) as ch:
            info = ch.stream_stream("/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                    request_serializer=reflection_pb2.ServerReflectionRequest.SerializeToString,
                                    response_deserializer=reflection_pb2.ServerReflectionResponse.FromString)
            return list(info(iter(requests), timeout=10))

    def test_reflection_lists_service(self):
        res = self.reflection([reflection_pb2.ServerReflectionRequest(list_services="")])
        self.assertEqual(len(res), 1)
        names = [s.name for s in res[0].list_services_response.service]
        self.assertIn(SERVICE, names)

    # The service's own descriptor is served (grpcurl / grpc_cli can describe and call it).
    def test_reflection_describes_service(self):
        res = self.reflection([reflection_pb2.ServerReflectionRequest(file_containing_symbol=SERVICE)])
        self.assertEqual(len(res), 1)
        self.assertEqual(res[0].WhichOneof("message_response"), "file_descriptor_response",
                         f"file_containing_symbol {SERVICE}: {res[0].error_response}")
        methods = set()
        for blob in res[0].file_descriptor_response.file_descriptor_proto:
            fd = descriptor_pb2.FileDescriptorProto.FromString(blob)
            for s in fd.service:
                if f"{fd.package}.{s.name}" == SERVICE:
                    methods |= {m.name for m in s.method}
        self.assertTrue({"Verify", "VerifyStream", "ScorePose", "ListModels"} <= methods, methods)


class SameResultsAsHvsVerify(unittest.TestCase):
    def check_dataset(self, name, root, csv, server, min_rows):
        ref_rc, ref = REF[name]
        self.assertGreaterEqual(len(read_csv_rows(ref)), min_rows, f"hvs verify on {name} accepted too little")
        py_out = os.path.join(TMP, f"{name}_python.csv")
        rc, so, se = run([sys.executable, CLIENT_PY, "verify", "--server", server.target, "--dataset", root,
                          "--hypotheses", csv, "--out", py_out])
        self.assertEqual(rc, ref_rc, f"python client exit code {rc}, hvs verify {ref_rc}\n{so}\n{se}")
        compare_results(self, ref, py_out)
        cc_out = os.path.join(TMP, f"{name}_cpp.csv")
        rc, so, se = run([CLI, "client", "verify", "--server", server.target, "--dataset", root,
                          "--hypotheses", csv, "--out", cc_out])
        self.assertEqual(rc, ref_rc, f"hvs client exit code {rc}, hvs verify {ref_rc}\n{so}\n{se}")
        compare_results(self, ref, cc_out, exact_text=True)
        return se

    def test_lmo(self):
        # Only obj 5 has a model: the 7 other rows are skipped with a message (exit code 1, as hvs verify).
        self.assertEqual(REF["lmo"][0], 1)
        se = self.check_dataset("lmo", LMO, LMO_CSV, SERVERS["lmo"], 1)
        self.assertIn("unknown obj_id 1", se)

    def test_demo(self):
        self.assertEqual(REF["demo"][0], 0)
        self.check_dataset("demo", DEMO, DEMO_CSV, SERVERS["demo"], 4)

    def test_damaged_rows_skipped_as_hvs_verify(self):
        # Rows `hvs verify` skips (not a number, a reflection, too few numbers, a bad id) and one whose R is
        # 3e-3 off a rotation (accepted, then projected onto the nearest rotation): the same output, exit 1.
        with open(DEMO_CSV) as f:
            lines = f.read().splitlines()
        good = lines[1].split(",")
        r = [float(x) for x in good[4].split()]
        off = " ".join("%.9g" % (v + (3e-3 if k == 1 else 0.0)) for k, v in enumerate(r))
        refl = " ".join("%.9g" % (-v) for v in r)
        lines += [",".join(good[:3] + ["abc"] + good[4:]),
                  ",".join(good[:4] + [refl] + good[5:]),
                  ",".join(good[:4] + [" ".join(good[4].split()[:8])] + good[5:]),
                  ",".join(["1", "x"] + good[2:]),
                  ",".join(good[:3] + ["0.99", off] + good[5:])]
        csv = os.path.join(TMP, "demo_damaged.csv")
        with open(csv, "w") as f:
            f.write("\ufeff" + "\n".join(lines) + "\n\n")
        ref = os.path.join(TMP, "demo_damaged_hvs_verify.csv")
        rc, so, se = run([CLI, "verify", "--dataset", DEMO, "--hypotheses", csv, "--out", ref, "--no-progress",
                          "--backend", BACKEND])
        self.assertEqual(rc, 1, so + se)
        out = os.path.join(TMP, "demo_damaged_python.csv")
        rc, so, se = run([sys.executable, CLIENT_PY, "verify", "--server", SERVERS["demo"].target, "--dataset",
                          DEMO, "--hypotheses", csv, "--out", out])
        self.assertEqual(rc, 1, so + se)
        self.assertEqual(se.count("skipped"), 4, se)
        compare_results(self, ref, out)

    def test_library_matches_cli(self):
        with hvs_client.connect(SERVERS["lmo"].target) as c:
            self.assertEqual(c.model_ids(), {5})
            res = c.verify(lmo_request())
        self.assertEqual(res.request_id, "000002_000003")
        rows = hvs_client.accepted_rows(res, 2, 3, 0.0)
        out = os.path.join(TMP, "lmo_library.csv")
        hvs_client.write_bop_csv(out, rows)
        compare_results(self, REF["lmo"][1], out)


class SameResultsAsHvsRecognize(unittest.TestCase):
    def test_demo(self):
        # The demo with its before frame (depth_before/): the rows of `hvs recognize`, and those of the C++ client.
        ref = os.path.join(TMP, "demo_hvs_recognize.csv")
        rc, so, se = run([CLI, "recognize", "--dataset", DEMO, "--out", ref, "--no-progress", "--backend", BACKEND])
        self.assertEqual(rc, 0, so + se)
        self.assertEqual(len(read_csv_rows(ref)), 4)
        py_out = os.path.join(TMP, "demo_python_recognize.csv")
        rc, so, se = run([sys.executable, CLIENT_PY, "recognize", "--server", SERVERS["demo"].target, "--dataset", DEMO,
                          "--out", py_out])
        self.assertEqual(rc, 0, so + se)
        self.assertIn("change_detection, 4 segment(s)", so)
        compare_results(self, ref, py_out, exact_text=True)
        cc_out = os.path.join(TMP, "demo_cpp_recognize.csv")
        rc, so, se = run([CLI, "client", "recognize", "--server", SERVERS["demo"].target, "--dataset", DEMO,
                          "--out", cc_out])
        self.assertEqual(rc, 0, so + se)
        compare_results(self, ref, cc_out, exact_text=True)

    def test_unknown_model_is_not_found(self):
        frame = hvs_client.load_bop_frame(DEMO, 1, 1, frame_id="x")
        with hvs_client.connect(SERVERS["demo"].target) as c:
            e = rpc_error(c.recognize, hvs_client.recognize_request(frame, "x", class_ids=["77"]))
            self.assertEqual(e.code(), grpc.StatusCode.NOT_FOUND, hvs_client.status_text(e))
            self.assertIn("options.class_ids: unknown model obj_000077", e.details())


class BadRequests(unittest.TestCase):
    def test_nan_transform_then_still_serving(self):
        with hvs_client.connect(SERVERS["lmo"].target) as c:
            req = lmo_request()
            req.detections[0].results[0].transform.r[4] = float("nan")
            e = rpc_error(c.verify, req)
            self.assertEqual(e.code(), grpc.StatusCode.INVALID_ARGUMENT, hvs_client.status_text(e))
            self.assertIn("detections[0].results[0].transform", e.details())
            req = lmo_request()
            del req.detections[0].results[0].transform.t[2]
            e = rpc_error(c.verify, req)
            self.assertEqual(e.code(), grpc.StatusCode.INVALID_ARGUMENT, hvs_client.status_text(e))
            self.assertIn("detections[0].results[0].transform.t", e.details())
            req = lmo_request()
            req.detections[0].results[0].hypothesis.class_id = "obj_000099"
            e = rpc_error(c.verify, req)
            self.assertEqual(e.code(), grpc.StatusCode.NOT_FOUND, hvs_client.status_text(e))
            self.assertIn("detections[0].results[0].hypothesis.class_id", e.details())
            # The server goes on serving.
            self.assertEqual(c.health(SERVICE), "SERVING")
            res = c.verify(lmo_request())
            self.assertEqual(sum(v.accepted for v in res.verifications), 1)

    # pixel_stride beyond 8 is refused at the edge, naming the field (not INTERNAL from the verifier).
    def test_pixel_stride_out_of_range(self):
        with hvs_client.connect(SERVERS["lmo"].target) as c:
            req = lmo_request()
            req.options.pixel_stride = 9
            e = rpc_error(c.verify, req)
            self.assertEqual(e.code(), grpc.StatusCode.INVALID_ARGUMENT, hvs_client.status_text(e))
            self.assertIn("options.pixel_stride", e.details())

    def test_unreachable_server(self):
        rc, so, se = run([sys.executable, CLIENT_PY, "models", "--server", "127.0.0.1:1", "--deadline-s", "5"])
        self.assertEqual(rc, 2, so + se)
        self.assertIn("UNAVAILABLE", se)


class Token(unittest.TestCase):
    def test_token(self):
        s = SERVERS["token"]
        with hvs_client.connect(s.target) as c:
            e = rpc_error(c.list_models)
            self.assertEqual(e.code(), grpc.StatusCode.UNAUTHENTICATED, hvs_client.status_text(e))
        with hvs_client.connect(s.target, token="wrong") as c:
            e = rpc_error(c.list_models)
            self.assertEqual(e.code(), grpc.StatusCode.UNAUTHENTICATED, hvs_client.status_text(e))
        with hvs_client.connect(s.target, token=TOKEN) as c:
            self.assertEqual(c.model_ids(), {5})
            self.assertEqual(sum(v.accepted for v in c.verify(lmo_request()).verifications), 1)
        rc, so, se = run([sys.executable, CLIENT_PY, "models", "--server", s.target])
        self.assertEqual(rc, 2, so + se)
        self.assertIn("UNAUTHENTICATED", se)
        out = os.path.join(TMP, "lmo_token.csv")
        rc, so, se = run([sys.executable, CLIENT_PY, "verify", "--server", s.target, "--dataset", LMO,
                          "--hypotheses", LMO_CSV, "--out", out, "--token-file", os.path.join(TMP, "token.txt")])
        self.assertEqual(rc, REF["lmo"][0], so + se)
        compare_results(self, REF["lmo"][1], out)

    def test_tls_token(self):
        s = SERVERS.get("tls")
        if s is None:
            self.skipTest("no openssl for a test certificate")
        with open(s.cert, "rb") as f:
            ca = f.read()
        with hvs_client.connect(s.target, tls_ca_pem=ca) as c:
            e = rpc_error(c.list_models)
            self.assertEqual(e.code(), grpc.StatusCode.UNAUTHENTICATED, hvs_client.status_text(e))
        with hvs_client.connect(s.target, tls_ca_pem=ca, token=TOKEN) as c:
            self.assertEqual(c.model_ids(), {5})
        rc, so, se = run([sys.executable, CLIENT_PY, "models", "--server", s.target, "--tls-ca", s.cert,
                          "--token-file", os.path.join(TMP, "token.txt")])
        self.assertEqual(rc, 0, so + se)
        self.assertIn("obj_000005", so)


def main():
    t0 = time.monotonic()
    ok = False
    try:
        start_servers()
        suite = unittest.defaultTestLoader.loadTestsFromModule(sys.modules[__name__])
        ok = unittest.TextTestRunner(verbosity=2).run(suite).wasSuccessful()
    except Exception as e:  # noqa: BLE001
        print(f"setup failed: {e}", file=sys.stderr)
    finally:
        for s in SERVERS.values():
            s.terminate()
        for name, s in SERVERS.items():
            rc = s.stop()
            if rc != 0:
                ok = False
                print(f"FAIL: hvs serve ({name}) exited with {rc} after SIGTERM:\n{s.log()}", file=sys.stderr)
            else:
                print(f"hvs serve ({name}) exited 0 after SIGTERM", file=sys.stderr)
        if ok:
            shutil.rmtree(TMP, ignore_errors=True)
        else:
            print(f"files kept in {TMP}", file=sys.stderr)
    print(f"test_python_client: {'OK' if ok else 'FAILED'} in {time.monotonic() - t0:.1f} s", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
