#!/usr/bin/env python3
"""Fills OUT/<target>/ with fuzz seeds: small files copied from ../shared/data (third-party, never committed)
and binary inputs generated here (binary PLY/PCD, glTF/GLB, PNG/JPEG/TIFF headers of every bit depth and
channel count the decoders take). The hand-written text seeds live in fuzz/seeds/. Usage: make_seeds.py DATA OUT"""
import base64, json, os, shutil, struct, sys, zlib

data, out = sys.argv[1], sys.argv[2]
MAX_COPY = 160 * 1024  # bytes: larger files slow every execution down without adding coverage


def put(target, name, payload):
    os.makedirs(os.path.join(out, target), exist_ok=True)
    with open(os.path.join(out, target, name), "wb") as f:
        f.write(payload)


# --- copies from the shared data ------------------------------------------------------------------------
routes = {".ply": "fuzz_ply", ".pcd": "fuzz_pcd", ".gltf": "fuzz_gltf", ".glb": "fuzz_gltf", ".csv": "fuzz_bop_csv",
          ".json": "fuzz_bop_json", ".png": "fuzz_png", ".jpg": "fuzz_png"}
for root, _, files in os.walk(data):
    for fn in sorted(files):
        ext = os.path.splitext(fn)[1].lower()
        path = os.path.join(root, fn)
        if ext in routes and os.path.getsize(path) <= MAX_COPY:
            rel = os.path.relpath(path, data).replace(os.sep, "_")
            os.makedirs(os.path.join(out, routes[ext]), exist_ok=True)
            shutil.copyfile(path, os.path.join(out, routes[ext], "shared_" + rel))

# --- PNG of every bit depth / colour type ------------------------------------------------------------------
def png(w, h, bit_depth, color_type, rows):
    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)
    raw = b"".join(b"\0" + r for r in rows)
    ihdr = struct.pack(">IIBBBBB", w, h, bit_depth, color_type, 0, 0, 0)
    extra = chunk(b"PLTE", bytes(range(12))) if color_type == 3 else b""
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + extra + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")

channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
for ct, ch in channels.items():
    for bd in ([8, 16] if ct != 3 else [8]):
        w, h = 5, 3
        rows = [bytes((x * 37 + y * 11 + c) & 255 for x in range(w) for c in range(ch * bd // 8)) for y in range(h)]
        put("fuzz_png", f"gen_ct{ct}_{bd}bit.png", png(w, h, bd, ct, rows))
put("fuzz_png", "gen_gray1bit.png", png(9, 2, 1, 0, [b"\xaa\x80", b"\x55\x00"]))
put("fuzz_png", "gen_huge_header.png", png(16385, 1, 16, 0, [b"\0\0"])[:60])
# JPEG headers: SOF0 of an 8x8 grey image (truncated scan) and a TIFF IFD with width/length.
put("fuzz_png", "gen_header.jpg", bytes.fromhex("ffd8ffe000104a46494600010100000100010000ffc0000b080008000801011100ffda0008010100003f00d2cf20ffd9"))
tiff = b"II*\0" + struct.pack("<I", 8) + struct.pack("<H", 3) + struct.pack("<HHII", 256, 3, 1, 4) + \
       struct.pack("<HHII", 257, 4, 1, 2) + struct.pack("<HHII", 258, 3, 1, 16) + struct.pack("<I", 0) + bytes(16)
put("fuzz_png", "gen_header.tif", tiff)

# --- binary PLY (both endians, lists of several types) -------------------------------------------------------
def ply_binary(endian):
    e = "<" if endian == "little" else ">"
    head = (f"ply\nformat binary_{endian}_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
            "element face 2\nproperty list uchar uint vertex_indices\nproperty int flags\nend_header\n").encode()
    body = b""
    for x, y in [(0, 0), (1, 0), (1, 1), (0, 1)]:
        body += struct.pack(e + "fffBBB", x, y, 0.0, 200, 100, 50)
    body += struct.pack(e + "BIIIi", 3, 0, 1, 2, 7) + struct.pack(e + "BIIIIi", 4, 0, 1, 2, 3, -1)
    return head + body
put("fuzz_ply", "gen_binary_le.ply", ply_binary("little"))
put("fuzz_ply", "gen_binary_be.ply", ply_binary("big"))

# --- binary and binary_compressed PCD ---------------------------------------------------------------------
pts = [(0.0, 0.0, 1.0, 0x00FF0000), (1.0, 0.0, 1.0, 0x0000FF00), (0.0, 1.0, 1.0, 0x000000FF)]
head = ("VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\n"
        "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA {}\n")
put("fuzz_pcd", "gen_binary.pcd", head.format("binary").encode() + b"".join(struct.pack("<fffI", *p) for p in pts))
soa = b"".join(struct.pack("<" + ("f" if k < 3 else "I"), p[k]) for k in range(4) for p in pts)
def lzf_literals(b):  # valid LZF: literal runs only, plus one back reference to exercise that path
    outb = b""
    for i in range(0, len(b), 32):
        part = b[i:i + 32]
        outb += bytes([len(part) - 1]) + part
    return outb
comp = lzf_literals(soa[:8]) + bytes([(3 - 2) << 5, 3]) + lzf_literals(soa[11:])  # copies 3 bytes from 4 back
put("fuzz_pcd", "gen_binary_compressed.pcd",
    head.format("binary_compressed").encode() + struct.pack("<II", len(comp), len(soa)) + comp)

# --- glTF: a textured, indexed, sparse, strip-and-fan, multi-node model; as .gltf (data URI) and .glb -------
pos = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
nrm = struct.pack("<9f", 0, 0, 1, 0, 0, 1, 0, 0, 1)
uv = struct.pack("<6f", 0, 0, 1, 0, 0, 1)
idx = struct.pack("<3H", 0, 1, 2) + b"\0\0"
sp_i = struct.pack("<B", 1) + b"\0\0\0"
sp_v = struct.pack("<3f", 2, 0, 0)
col = struct.pack("<12B", 255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 128)
blob = pos + nrm + uv + idx + sp_i + sp_v + col
offs, o = [], 0
for part in (pos, nrm, uv, idx, sp_i, sp_v, col):
    offs.append((o, len(part)))
    o += len(part)
tex_png = png(2, 2, 8, 2, [bytes([255, 0, 0, 0, 255, 0]), bytes([0, 0, 255, 255, 255, 255])])
doc = {
    "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
    "nodes": [{"children": [1, 2], "translation": [0, 0, 1], "extras": {"hvs_sites": [{"position": [0, 0, 0], "normal": [0, 0, 1], "name": "a"}]}},
              {"mesh": 0, "rotation": [0, 0, 0.7071, 0.7071], "scale": [1, 2, 1]},
              {"mesh": 1, "matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1]}],
    "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "material": 0}]},
               {"primitives": [{"attributes": {"POSITION": 4, "COLOR_0": 5}, "mode": 5, "material": 1},
                               {"attributes": {"POSITION": 0}, "mode": 6}]}],
    "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "baseColorFactor": [1, 1, 1, 1]}},
                  {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.2, 0.1, 0.5]}, "alphaMode": "BLEND"}],
    "textures": [{"source": 0}],
    "images": [{"uri": "data:image/png;base64," + base64.b64encode(tex_png).decode()}],
    "accessors": [
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
        {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
        {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC2"},
        {"bufferView": 3, "componentType": 5123, "count": 3, "type": "SCALAR"},
        {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
         "sparse": {"count": 1, "indices": {"bufferView": 4, "componentType": 5121}, "values": {"bufferView": 5}}},
        {"bufferView": 6, "componentType": 5121, "normalized": True, "count": 3, "type": "VEC4"}],
    "bufferViews": [{"buffer": 0, "byteOffset": a, "byteLength": b} for a, b in offs],
    "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
}
put("fuzz_gltf", "gen_features.gltf", json.dumps(doc).encode())
doc["buffers"] = [{"byteLength": len(blob)}]
js = json.dumps(doc).encode()
js += b" " * (-len(js) % 4)
binc = blob + b"\0" * (-len(blob) % 4)
glb = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(js) + 8 + len(binc)) + struct.pack("<II", len(js), 0x4E4F534A) + js + \
      struct.pack("<II", len(binc), 0x004E4942) + binc
put("fuzz_gltf", "gen_features.glb", glb)

# --- glTF uri forms (core/file_access.hpp): fuzz_gltf.cpp lays out inside.bin, ../secret.bin, link.bin, fifo.bin ---
for i, uri in enumerate(["inside.bin", "../secret.bin", "%2e%2e/secret.bin", "..%2Fsecret.bin", "link.bin", "fifo.bin",
                         "sub/../inside.bin", "/etc/passwd", "/proc/self/environ", "file:///etc/passwd", "file:inside.bin",
                         "data:application/octet-stream;base64," + base64.b64encode(pos).decode()]):
    d = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
         "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
         "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
         "bufferViews": [{"buffer": 0, "byteLength": 36}],
         "buffers": [{"byteLength": 36 if uri.startswith("data:") else 4096, "uri": uri}]}
    put("fuzz_gltf", "gen_uri_%02d.gltf" % i, json.dumps(d).encode())
