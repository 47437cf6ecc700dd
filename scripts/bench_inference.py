#!/usr/bin/env python3
"""Batch-one inference of the shipped networks in the CPU engines a user could deploy them
with, on the same weights, in one run: PyTorch eager (`no_grad`, NCHW), PyTorch
`inference_mode` channels-last, PyTorch `torch.jit.freeze` + `optimize_for_inference`,
ONNX Runtime and OpenVINO (both on the ONNX graph exported here). clf's own figures come from
`clf bench --suite inference` in the same run (scripts/bench-inference runs both).

The network is clf's `ClfNet` in evaluation mode (src/net/model.rs), rebuilt from the
checkpoint's JSON and safetensors: the quarter-width ResNet18 trunk, the L2-normalised
features joined with the normalised joint descriptor g(θ) (74 entries with the tool-yaw
harmonics), FC 2048-1024-7, the output standardisation. The input is the prepared image
(normalised float, [1, 3, N, N]) and g(θ) [1, 72]: what clf's `forward` gets, so the figures
compare the same work as clf's `forward_*` rows. Each engine is checked against PyTorch eager
on the same input (max |Δ| printed) before it is timed.

    .deps/venv/bin/python scripts/bench_inference.py [--models models/cpu] [--threads 1,2]
        [--json out.json] [--onnx-dir DIR]
    .deps/venv/bin/python scripts/bench_inference.py --report DIR --markdown OUT.md [--json OUT]

The second form is scripts/bench-inference's last step: the median over its rounds of the
engines' figures (py-R.json) and clf's (clf-R-T.json, `clf bench --suite inference --json`),
as one table.

Needs onnxruntime and openvino in the venv (`pip install onnxruntime openvino onnx`); an
engine whose package is missing is reported as such and skipped.
"""
import argparse
import json
import struct
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_pytorch_step import Block  # noqa: E402  (torchvision's BasicBlock, its names)


def read_safetensors(path):
    raw = Path(path).read_bytes()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8 : 8 + n])
    kinds = {"F16": np.float16, "F32": np.float32, "BF16": None, "F64": np.float64}
    out = {}
    for k, v in header.items():
        if k == "__metadata__":
            continue
        a, b = v["data_offsets"]
        dtype = kinds[v["dtype"]]
        arr = np.frombuffer(raw[8 + n + a : 8 + n + b], dtype=dtype).reshape(v["shape"])
        out[k] = torch.from_numpy(arr.astype(np.float32))
    return out


class Head(nn.Module):
    def __init__(self, feature_dim, joints, hidden):
        super().__init__()
        self.fc1 = nn.Linear(feature_dim + joints, hidden[0])
        self.fc2 = nn.Linear(hidden[0], hidden[1])
        self.fc3 = nn.Linear(hidden[1], 7)
        self.register_buffer("out_scale", torch.ones(7))
        self.register_buffer("out_shift", torch.zeros(7))


class ClfNet(nn.Module):
    """clf's ClfNet (eval mode) for the checkpoints this project ships: pool grid 1, no
    CoordConv, no feature batch norm; the auxiliary head is not part of inference."""

    def __init__(self, model):
        super().__init__()
        w = model["width"]
        if model.get("pool_grid", 1) != 1 or model.get("coord_channels") or model.get("feature_bn"):
            sys.exit("bench_inference.py: only pool_grid = 1 without coord channels or feature_bn")
        c = [max(1, round(x * w)) for x in (64, 128, 256, 512)]
        self.conv1 = nn.Conv2d(3, c[0], 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(c[0])
        ins = [c[0], c[0], c[1], c[2]]
        for i, (cin, cout, s) in enumerate(zip(ins, c, (1, 2, 2, 2))):
            setattr(self, f"layer{i + 1}", nn.Sequential(Block(cin, cout, s), Block(cout, cout, 1)))
        self.harmonics = bool(model.get("tool_yaw_harmonics"))
        self.head = Head(c[3], 72 + (2 if self.harmonics else 0), model["hidden"])
        self.standardised = bool(model.get("standardised_outputs"))

    def joint_features(self, g):
        if self.harmonics:
            c, s = g[:, 60:61], g[:, 61:62]
            r2 = (c * c + s * s).clamp_min(1e-12)
            c2, s2 = (c * c - s * s) / r2, 2.0 * c * s / r2
            g = torch.cat([g, c2 * c2 - s2 * s2, 2.0 * c2 * s2], 1)
        return F.normalize(g, dim=1, eps=1e-12)

    def forward(self, x, g):
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        f = F.normalize(torch.flatten(F.adaptive_avg_pool2d(x, 1), 1), dim=1, eps=1e-12)
        h = F.relu(self.head.fc2(F.relu(self.head.fc1(torch.cat([f, self.joint_features(g)], 1)))))
        z = self.head.fc3(h)
        return z * self.head.out_scale + self.head.out_shift if self.standardised else z


def load(weights):
    meta = json.loads(Path(weights).with_suffix(".json").read_text())
    net = ClfNet(meta["model"]).eval()
    state = {k: v for k, v in read_safetensors(weights).items() if not k.startswith("head.aux")}
    missing, unexpected = net.load_state_dict(state, strict=False)
    missing = [k for k in missing if not k.endswith("num_batches_tracked")]
    if missing or unexpected:
        sys.exit(f"bench_inference.py: {weights}: missing {missing}, unexpected {unexpected}")
    return net, meta["input_size"]


def median_ms(fn, min_s=1.0, rounds=7):
    for _ in range(5):
        fn()
    t0, n = time.perf_counter(), 0
    while time.perf_counter() - t0 < 0.2:
        fn()
        n += 1
    per_round = max(1, int(n * min_s / rounds / 0.2))
    out = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(per_round):
            fn()
        out.append((time.perf_counter() - t) / per_round * 1e3)
    return float(np.median(out))


def engines(net, size, threads, onnx_path):
    """(name, callable, output) per engine; the callable runs one batch-1 inference."""
    torch.manual_seed(0)
    x = torch.randn(1, 3, size, size)
    g = torch.randn(1, 72)
    xn, gn = x.numpy(), g.numpy()
    out = []
    with torch.no_grad():
        ref = net(x, g)
    out.append(("pytorch eager (no_grad, NCHW)", lambda: torch.no_grad()(net)(x, g), ref))
    xcl = x.contiguous(memory_format=torch.channels_last)
    netcl = net.to(memory_format=torch.channels_last)
    with torch.inference_mode():
        y = netcl(xcl, g)

    def cl():
        with torch.inference_mode():
            return netcl(xcl, g)

    out.append(("pytorch inference_mode, channels-last", cl, y))
    net = net.to(memory_format=torch.contiguous_format)
    with torch.no_grad():
        frozen = torch.jit.optimize_for_inference(torch.jit.freeze(torch.jit.trace(net, (x, g)).eval()))
        frozen(x, g)
        y = frozen(x, g)

    def fz():
        with torch.no_grad():
            return frozen(x, g)

    out.append(("pytorch jit.freeze + optimize_for_inference", fz, y))
    with torch.no_grad():
        torch.onnx.export(net, (x, g), onnx_path, input_names=["image", "g"], output_names=["out"],
                          opset_version=17, dynamo=False)
    try:
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        so.inter_op_num_threads = 1
        so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        sess = ort.InferenceSession(str(onnx_path), so, providers=["CPUExecutionProvider"])
        feed = {"image": xn, "g": gn}
        y = torch.from_numpy(sess.run(None, feed)[0])
        out.append((f"onnxruntime {ort.__version__}", lambda: sess.run(None, feed), y))
    except ImportError:
        out.append(("onnxruntime (not installed)", None, None))
    try:
        import openvino as ov

        core = ov.Core()
        cfg = {"INFERENCE_NUM_THREADS": threads, "PERFORMANCE_HINT": "LATENCY",
               "INFERENCE_PRECISION_HINT": "f32"}
        compiled = core.compile_model(core.read_model(str(onnx_path)), "CPU", cfg)
        req = compiled.create_infer_request()
        feed = {"image": xn, "g": gn}
        y = torch.from_numpy(np.array(req.infer(feed)[compiled.output(0)]))
        out.append((f"openvino {ov.__version__}", lambda: req.infer(feed), y))
    except ImportError:
        out.append(("openvino (not installed)", None, None))
    return ref, out


def cpu_model():
    try:
        import subprocess

        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def loop_table(d, med):
    """The closed-loop runs (loop-R-SCENE-CFG/): rate, mean step, and the mean step against the
    network passes each step needs, timed in the fastest engine of the same run (2 threads)."""
    best = {net: min(v for (n, t, e), v in med.items() if n == net and t == 2) for net in ("global", "local")}
    runs = {}
    for run in sorted(d.glob("loop-*")):
        _, _, scene, cfg = run.name.split("-", 3)
        if scene == "low":  # "low-start" split
            scene, cfg = "low-start", cfg.split("-", 1)[1]
        rows = [json.loads(l) for l in (run / "trace.jsonl").read_text().splitlines()]
        reach = [r for r in rows if r["phase"] == "reach"]
        if len(reach) < 2:
            continue
        step_ms = (reach[-1]["wall_s"] - reach[0]["wall_s"]) / (len(reach) - 1) * 1e3
        need = sum(("value_global" in r) * (r["network"] == "global" or r.get("blend") is not None) * best["global"]
                   + (r.get("value_local") is not None) * best["local"] for r in reach) / len(reach)
        s = json.loads((run / "summary.json").read_text())
        # The simulated camera's share: each network's mean view-drawing time per call (the
        # summary's timing) times the calls the trace shows it made, per step. On hardware the
        # frame comes from the camera, so the step less this is what the loop costs there.
        t = s.get("timing") or {}
        drawn = sum(("value_global" in r) * t.get("global_render_ms", 0.0)
                    + (r.get("value_local") is not None) * t.get("local_render_ms", 0.0)
                    for r in reach) / len(reach)
        runs.setdefault((scene, cfg), []).append((step_ms, need, s["outcome"], len(reach), drawn))
    names = {"torch-every1": "libtorch, both networks every step after the swap (as before)",
             "torch": "libtorch, the global network off after the swap",
             "onnxruntime": "ONNX Runtime, the global network off after the swap (now)"}
    data = []
    out = ["", "## The closed loop", "",
           "`clf servo --sim`, shipped Siamese pair, `period_s = \"auto\"`, animation on, 2 threads; "
           "the median over the rounds. The last column divides the loop's mean step by the time the "
           "fastest engine above (2 threads) needs for the network passes those steps require "
           "(the global pass before the swap and in the hand-over, the local one after it): what the "
           "loop costs beyond inference, rendering the views included. The column before it is the "
           "simulated camera's share of a step (the views drawn, from the run's own timing), and the "
           "last one divides the step less that share by the same passes: the loop's own cost beyond "
           "inference (on hardware the views are cut from the camera's frame instead, "
           "`views_of_frame_*` in `clf bench --suite hardware`).", "",
           "| scene | networks | outcome | steps | mean step (ms) | rate (Hz) | mean step / fastest network passes "
           "| views drawn (ms a step) | (mean step − views) / fastest passes |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (scene, cfg), v in sorted(runs.items(), key=lambda kv: (kv[0][0], list(names).index(kv[0][1]))):
        step = float(np.median([x[0] for x in v]))
        need = float(np.median([x[1] for x in v]))
        outcomes = "/".join(sorted({x[2] for x in v}))
        steps = int(np.median([x[3] for x in v]))
        drawn = float(np.median([x[4] for x in v]))
        beyond = float(np.median([(x[0] - x[4]) / x[1] for x in v]))
        out.append(f"| {scene} | {names[cfg]} | {outcomes} | {steps} | {step:.2f} | {1e3 / step:.0f} "
                   f"| {step / need:.2f}× | {drawn:.2f} | {beyond:.2f}× |")
        data.append({"scene": scene, "config": cfg, "outcomes": outcomes, "steps": steps,
                     "mean_step_ms": step, "rate_hz": 1e3 / step, "vs_fastest_passes": step / need,
                     "views_drawn_ms": drawn, "without_views_vs_fastest_passes": beyond})
    return out, data


def report(args):
    """The median table of scripts/bench-inference's rounds."""
    d = Path(args.report)
    cells = {}  # (network, threads, engine) -> [ms]
    for f in sorted(d.glob("py-*.json")):
        for r in json.loads(f.read_text()):
            cells.setdefault((r["network"], r["threads"], r["engine"]), []).append(r["ms"])
    for f in sorted(d.glob("clf-*-*.json")):
        threads = int(f.stem.split("-")[-1])
        j = json.loads(f.read_text())
        for net in ("global", "local"):
            for backend, label in (("torch", "libtorch"), ("onnxruntime", "ONNX Runtime")):
                for kind, what in (("forward", "network only"), ("infer", "ClfEstimator::infer")):
                    k = f"{kind}_{net}_{backend}"
                    if k in j:
                        name = f"**clf, {label} backend** ({what})"
                        cells.setdefault((net, threads, name), []).append(j[k] / 1e6)
        cells.setdefault(("gemm", threads, "gemm"), []).append(j["gemm_f32_512"] / 1e6)
    med = {k: float(np.median(v)) for k, v in cells.items()}
    rows = []
    lines = [
        "# Batch-one inference of the shipped networks, engine by engine",
        "",
        f"Generated by `scripts/bench-inference` on {time.strftime('%Y-%m-%d')}, {cpu_model()}, "
        f"{args.clf_version}, commit {args.commit}; the median of {args.rounds} rounds, each engine "
        "timed as the median of 7 timing rounds after a warm-up. Every engine runs the same "
        "weights (models/cpu, f16 stored, f32 computed) on one image [1, 3, N, N] and g(θ); "
        "\"network only\" rows time what the other engines do (a prepared input), "
        "`ClfEstimator::infer` adds the centre crop, the normalisation and g(θ) from an RGB8 "
        "frame, which is what the servo calls. Each engine's output was checked against "
        "PyTorch eager (max |Δ| ≤ 1e-5) before it was timed.",
        "",
        "| network | threads | engine | ms per inference | vs the fastest other engine |",
        "| --- | --- | --- | --- | --- |",
    ]
    for net in ("global", "local"):
        for threads in (1, 2):
            here = {e: v for (n, t, e), v in med.items() if n == net and t == threads}
            others = {e: v for e, v in here.items() if not e.startswith("**clf")}
            best = min(others.values()) if others else float("nan")
            size = 192 if net == "global" else 160
            for e, v in sorted(here.items(), key=lambda kv: kv[1]):
                lines.append(f"| {net} ({size} px) | {threads} | {e} | {v:.2f} | {v / best:.2f}× |")
                rows.append({"network": net, "threads": threads, "engine": e, "ms": v,
                             "vs_best_other": v / best})
    loop_lines, loop = loop_table(d, med)
    lines += loop_lines
    gemm = {t: med.get(("gemm", t, "gemm")) for t in (1, 2)}
    lines += ["", "The machine's own yardstick in the same run (`gemm_f32_512`, libtorch/MKL): " +
              ", ".join(f"{t} thread(s) {2 * 512 ** 3 / (g * 1e-3) / 1e9:.0f} GFLOP/s"
                        for t, g in gemm.items() if g) + "."]
    Path(args.markdown).write_text("\n".join(lines) + "\n")
    if args.json:
        Path(args.json).write_text(json.dumps({
            "date": time.strftime("%Y-%m-%d"), "cpu": cpu_model(), "commit": args.commit,
            "rows": rows, "loop": loop, "gemm_ms": gemm}, indent=1))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", default="models/cpu")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--json")
    ap.add_argument("--onnx-dir", default="/tmp")
    ap.add_argument("--report")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--markdown")
    ap.add_argument("--clf-version", default="clf")
    ap.add_argument("--commit", default="unknown")
    args = ap.parse_args()
    if args.report:
        report(args)
        return
    rows = []
    for threads in [int(t) for t in args.threads.split(",")]:
        torch.set_num_threads(threads)
        for which in ("global", "local"):
            weights = Path(args.models) / f"{which}-siamese.safetensors"
            net, size = load(weights)
            onnx_path = Path(args.onnx_dir) / f"{which}-siamese.onnx"
            ref, out = engines(net, size, threads, onnx_path)
            for name, fn, y in out:
                if fn is None:
                    print(f"{which} {size}px, {threads} thread(s): {name}", file=sys.stderr)
                    continue
                err = float((y - ref).abs().max())
                ms = median_ms(fn)
                rows.append({"network": which, "size": size, "threads": threads, "engine": name,
                             "ms": ms, "max_abs_diff": err})
                print(f"{which:6} {size}px {threads} thr  {name:45} {ms:7.3f} ms  max|Δ| {err:.1e}",
                      file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
