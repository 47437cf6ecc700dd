"""Where the non-grasps of a Table II run stop, from its failures/ folder (2026-12-23).

For each failed trial: the tool's offset from its target cube in the base frame at the end
(x points from the base toward the camera, so x is the camera's depth axis), the target to its
nearest other cube, V-hat and the true V_eta, and, with --trace, the approach every 12 steps.

    python3 reports/cpu/reality-gap/probes/stops_geometry.py runs/val/shipped-s8/failures [--trace TRIAL]
"""
import json
import math
import sys
import tomllib
from pathlib import Path


def trial(folder):
    scene = tomllib.loads((folder / "scene.toml").read_text())
    trace = [json.loads(line) for line in (folder / "trace.jsonl").read_text().splitlines()]
    return [c["position"] for c in scene["cubes"]], trace


def main():
    root = Path(sys.argv[1])
    show = sys.argv[sys.argv.index("--trace") + 1] if "--trace" in sys.argv else None
    for folder in sorted(p for p in root.iterdir() if (p / "trace.jsonl").exists()):
        cubes, trace = trial(folder)
        last = trace[-1]
        a = cubes[last["cube"]]
        others = [c for i, c in enumerate(cubes) if i != last["cube"]]
        b = min(others, key=lambda c: math.dist(c, a)) if others else a
        t = last["tool_xyz"]
        print(f"{folder.name:16s} tool - target x {100 * (t[0] - a[0]):+5.1f} y {100 * (t[1] - a[1]):+5.1f} "
              f"z {100 * t[2]:4.1f} cm | target -> other x {100 * (b[0] - a[0]):+5.1f} y {100 * (b[1] - a[1]):+5.1f} | "
              f"V-hat {last['value_hat']:.3f} V_eta {last['value_true_eta']:.3f} under {last['network']}")
        if show and folder.name.endswith(show):
            for r in trace[::12]:
                p = r["tool_xyz"]
                print(f"    t {r['t']:4.2f} {r['network']:6s} tool - target ({100 * (p[0] - a[0]):+5.1f}, "
                      f"{100 * (p[1] - a[1]):+5.1f}, {100 * p[2]:4.1f}) cm  V-hat {r['value_hat']:.3f}  "
                      f"V_eta {r['value_true_eta']:.3f}")


if __name__ == "__main__":
    main()
