#!/usr/bin/env python3
"""How much the trunk's memory layout costs: one training step (forward, backward, Adam) of the
quarter-width ResNet18 trunk at 160 px, batch 64, 2 threads, on the same libtorch as clf
(torch 2.13.0 in .deps/venv), with the input NCHW-contiguous or channels-last (the layout
`ClfNet::prepare_images` produces: HWC bytes permuted as a view), in fp32 and under bf16
autocast. Prints samples/s (median of 7 steps after one warm-up).

    .deps/venv/bin/python scripts/probe_channels_last.py
"""
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_pytorch_step import Net  # noqa: E402  (the trunk the step benchmark uses; 2 threads)


def samples_per_s(channels_last, bf16, size=160, batch=64, steps=8):
    torch.manual_seed(0)
    net = Net()
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    x = torch.rand(batch, size, size, 3).permute(0, 3, 1, 2)  # HWC as stored: channels-last
    if not channels_last:
        x = x.contiguous()
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            f = net.features(x)  # trunk + L2 normalisation
        loss = f.float().sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t)
    times = sorted(times[1:])
    return batch / times[len(times) // 2]


for bf16 in (False, True):
    for cl in (False, True):
        layout = "channels-last" if cl else "contiguous"
        print(f"{'bf16' if bf16 else 'fp32'} {layout:13s} {samples_per_s(cl, bf16):6.0f} samples/s", flush=True)
