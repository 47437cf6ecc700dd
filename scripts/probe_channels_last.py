#!/usr/bin/env python3
"""How much the trunk's memory layout costs: one training step (forward, backward, Adam) of the
quarter-width ResNet18 trunk at 160 px, batch 64, 2 threads, on the same libtorch as clf
(torch 2.13.0 in .deps/venv), with the input NCHW-contiguous or channels-last (the layout
`ClfNet::prepare_images` produces: HWC bytes permuted as a view), in fp32 and under bf16
autocast. Prints samples/s (median of 7 steps after one warm-up).

    .deps/venv/bin/python scripts/probe_channels_last.py
"""
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

torch.set_num_threads(2)


def block(cin, cout, stride):
    down = None
    if stride != 1 or cin != cout:
        down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))
    body = nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(),
        nn.Conv2d(cout, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout))
    return body, down


class Block(nn.Module):
    def __init__(self, cin, cout, stride):
        super().__init__()
        self.body, self.down = block(cin, cout, stride)

    def forward(self, x):
        return F.relu(self.body(x) + (self.down(x) if self.down is not None else x))


def trunk(width=0.25):
    c = [round(64 * width * k) for k in (1, 2, 4, 8)]
    layers, cin = [nn.Conv2d(3, c[0], 7, 2, 3, bias=False), nn.BatchNorm2d(c[0]), nn.ReLU(),
                   nn.MaxPool2d(3, 2, 1)], c[0]
    for i, co in enumerate(c):
        layers += [Block(cin, co, 1 if i == 0 else 2), Block(co, co, 1)]
        cin = co
    return nn.Sequential(*layers, nn.AdaptiveAvgPool2d(1), nn.Flatten())


def samples_per_s(channels_last, bf16, size=160, batch=64, steps=8):
    torch.manual_seed(0)
    net = trunk()
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    x = torch.rand(batch, size, size, 3).permute(0, 3, 1, 2)  # HWC as stored: channels-last
    if not channels_last:
        x = x.contiguous()
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            f = net(x)
        loss = F.normalize(f.float(), dim=1).sum()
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
