#!/usr/bin/env python3
"""The peers of `clf bench`'s kinematics and render figures, timed in the same run: Robotics
Toolbox for Python (its DH UR5, `fkine`, `jacobe` and `jacob0`, the fastest of its call
paths: the DHRobot methods and the compiled ETS) and
PyBullet's CPU TinyRenderer drawing the shipped UR5 URDF, a table and three cubes from the
paper's camera (1.7 m from the base, 0.85 m up, pitched 21° down, 45° vertical field of view)
at 224 × 224 and 1280 × 768. scripts/bench-peers runs it beside `clf bench --suite
kinematics,render` and writes the ratios.

    .deps/venv/bin/python scripts/bench_peers.py --json out.json
"""
import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_inference import median_ms  # noqa: E402  (one timing harness for both scripts)

ROOT = Path(__file__).resolve().parent.parent
Q = np.array([0.1, -1.2, 1.3, -1.6, -1.5, 0.2])


def per_call_ns(fn, min_s=0.5):
    """bench_inference.py's timing (the median of 7 rounds after a warm-up), in ns."""
    return median_ms(fn, min_s=min_s) * 1e6


def rtb_figures():
    import roboticstoolbox as rtb

    out = {}
    # The DH model (rtb.models.UR5, the URDF one, fetches its meshes from the network).
    dh = rtb.models.DH.UR5()
    ets = dh.ets()
    cands = {
        "fkine": [("DH.fkine", lambda: dh.fkine(Q)), ("ets.fkine", lambda: ets.fkine(Q)),
                  ("ets.eval", lambda: ets.eval(Q))],
        "jacobe": [("DH.jacobe", lambda: dh.jacobe(Q)), ("ets.jacobe", lambda: ets.jacobe(Q))],
        "jacob0": [("DH.jacob0", lambda: dh.jacob0(Q)), ("ets.jacob0", lambda: ets.jacob0(Q))],
    }
    for what, fns in cands.items():
        timed = []
        for name, fn in fns:
            try:
                timed.append((per_call_ns(fn), name))
            except Exception as e:  # a call path this version lacks
                print(f"rtb {name}: {e}")
        best = min(timed)
        out[what] = {"ns": best[0], "call": best[1], "all": {n: t for t, n in timed}}
    out["version"] = rtb.__version__
    return out


def pybullet_figures():
    import pybullet as p

    cid = p.connect(p.DIRECT)
    p.loadURDF(str(ROOT / "models/ur5.urdf"), useFixedBase=True)
    table = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.4, 0.6, 0.01], rgbaColor=[0.6, 0.5, 0.4, 1])
    p.createMultiBody(baseVisualShapeIndex=table, basePosition=[0.5, 0.0, -0.01])
    cube = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.025] * 3, rgbaColor=[0.9, 0.1, 0.1, 1])
    for xy, yaw in (((0.40, -0.30), 0.35), ((0.55, 0.05), -0.6), ((0.35, 0.35), 1.05)):
        p.createMultiBody(baseVisualShapeIndex=cube, basePosition=[xy[0], xy[1], 0.025],
                          baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]))
    eye = [1.7, 0.0, 0.85]
    pitch = math.radians(21.0)
    target = [eye[0] - math.cos(pitch), 0.0, eye[2] - math.sin(pitch)]
    view = p.computeViewMatrix(eye, target, [0, 0, 1])
    out = {"version": p.getAPIVersion()}
    for w, h, key in ((224, 224, "render_224"), (448, 448, "render_448"), (1280, 768, "render_raw")):
        proj = p.computeProjectionMatrixFOV(45.0, w / h, 0.05, 5.0)
        fn = lambda: p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER)
        out[key] = {"ns": per_call_ns(fn, min_s=1.0)}
    p.disconnect(cid)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", required=True)
    args = ap.parse_args()
    Path(args.json).write_text(json.dumps({"rtb": rtb_figures(), "pybullet": pybullet_figures()}, indent=1))


if __name__ == "__main__":
    main()
