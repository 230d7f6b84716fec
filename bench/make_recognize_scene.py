#!/usr/bin/env python3
"""Writes the scene of issue 5's whole-recognize target -- five objects apart on a table, eight models -- as a
BOP dataset for `hvs synth --table` to render and `hvs recognize` to find (bench/recognize_scene.sh runs all).

    bench/make_recognize_scene.py OUT_DIR [--shared ../shared]

Models (links, not copies): the seven YCB-Video models of ../shared/data/ycbv_sample (obj_ids 1, 3, 8, 9, 11,
14, 21; BOP PLY in millimetres) and the project's label box (assets/label_box.glb, metres) as obj_id 30. On the
table (world z = 0, z up), each standing on its model-frame base (R = a turn about z, lowest point on the table):
the master chef can (1), sugar box (3), gelatin box (8), mug (14) and foam brick (21), 13 cm or more apart. The
potted meat can (9), the pitcher (11) and the label box (30) are models without an instance. Camera: the demo's
intrinsics (640 x 480, f = 580 px), 0.8 m from the table centre, 50 degrees down.
"""
import argparse
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

# obj_id: (x, y) on the table [mm], yaw about z [deg]
PLACED = {1: (-150, 60, 20), 3: (0, 130, -30), 8: (150, 40, 60), 14: (-80, -90, 110), 21: (95, -100, -15)}
YCB_IDS = [1, 3, 8, 9, 11, 14, 21]
LABEL_BOX_ID = 30


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def matvec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def flat(m):
    return [m[i][j] for i in range(3) for j in range(3)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--shared", default=os.path.join(ROOT, "..", "shared"))
    a = ap.parse_args()
    ycb = os.path.abspath(os.path.join(a.shared, "data", "ycbv_sample", "models"))
    info_path = os.path.join(ycb, "models_info.json")
    if not os.path.isfile(info_path):
        sys.exit(f"make_recognize_scene: {info_path} not found (pass --shared)")
    info = json.load(open(info_path))
    models = os.path.join(a.out, "models")
    scene = os.path.join(a.out, "test", "000001")
    os.makedirs(models, exist_ok=True)
    os.makedirs(scene, exist_ok=True)
    links = {f"obj_{i:06d}.ply": os.path.join(ycb, f"obj_{i:06d}.ply") for i in YCB_IDS}
    links[f"obj_{LABEL_BOX_ID:06d}.glb"] = os.path.join(ROOT, "assets", "label_box.glb")
    for name, target in links.items():
        if not os.path.isfile(target):
            sys.exit(f"make_recognize_scene: model {target} not found")
        path = os.path.join(models, name)
        if os.path.lexists(path):
            os.remove(path)
        os.symlink(target, path)
    json.dump({str(i): info[str(i)] for i in YCB_IDS}, open(os.path.join(models, "models_info.json"), "w"), indent=1)

    # Camera: OpenCV axes (x right, y down, z forward); forward = (0, cos e, -sin e) in the world.
    e = math.radians(50)
    R_w2c = [[1, 0, 0], [0, -math.sin(e), -math.cos(e)], [0, math.cos(e), -math.sin(e)]]
    target = [0, 20, 40]
    centre = [target[0], target[1] - 800 * math.cos(e), target[2] + 800 * math.sin(e)]
    t_w2c = [-x for x in matvec(R_w2c, centre)]
    K = [580, 0, 319.5, 0, 580, 239.5, 0, 0, 1]
    json.dump({"cx": 319.5, "cy": 239.5, "fx": 580, "fy": 580, "width": 640, "height": 480, "depth_scale": 1.0},
              open(os.path.join(a.out, "camera.json"), "w"))
    json.dump({"1": {"cam_K": K, "depth_scale": 1.0, "cam_R_w2c": flat(R_w2c), "cam_t_w2c": t_w2c}},
              open(os.path.join(scene, "scene_camera.json"), "w"), indent=1)
    gt = []
    for obj, (x, y, yaw) in PLACED.items():
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        R_w_m = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        t_w_m = [x, y, -info[str(obj)]["min_z"]]
        R = matmul(R_w2c, R_w_m)
        t = [u + v for u, v in zip(matvec(R_w2c, t_w_m), t_w2c)]
        gt.append({"cam_R_m2c": flat(R), "cam_t_m2c": t, "obj_id": obj})
    json.dump({"1": gt}, open(os.path.join(scene, "scene_gt.json"), "w"), indent=1)
    print(f"{a.out}: {len(links)} models, {len(gt)} objects on the table")


if __name__ == "__main__":
    main()
