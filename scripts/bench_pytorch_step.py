#!/usr/bin/env python3
"""The yardstick for `clf bench`'s train_step and infer_global: the same Siamese training
step written in PyTorch on the same libtorch (torch 2.13.0 in .deps/venv).

Quarter-width ResNet18 trunk (16, 32, 64, 128 channels), FC 2048-1024-7 head on
[normalised features, normalised g] (g random here, as the step's cost does not depend on
its values), 7 x B head rows, loss = l_D + 0.5 l_C, Adam, batch 32, N = 128, 2 threads.

    .deps/venv/bin/python scripts/bench_pytorch_step.py
"""
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

torch.set_num_threads(2)
torch.manual_seed(0)


class Block(nn.Module):
    """torchvision's BasicBlock, with its parameter names (scripts/bench_inference.py loads
    clf's checkpoints into it)."""

    def __init__(self, cin, cout, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        y = self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x)))))
        return F.relu(y + (self.downsample(x) if self.downsample is not None else x))


class Net(nn.Module):
    def __init__(self, width=0.25):
        super().__init__()
        c = [round(64 * width), round(128 * width), round(256 * width), round(512 * width)]
        self.conv1 = nn.Conv2d(3, c[0], 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(c[0])
        layers, cin = [], c[0]
        for i, co in enumerate(c):
            s = 1 if i == 0 else 2
            layers += [Block(cin, co, s), Block(co, co, 1)]
            cin = co
        self.layers = nn.Sequential(*layers)
        self.fc1 = nn.Linear(c[3] + 72, 2048)
        self.fc2 = nn.Linear(2048, 1024)
        self.fc3 = nn.Linear(1024, 7)

    def features(self, x):
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        return F.normalize(F.adaptive_avg_pool2d(self.layers(x), 1).flatten(1), dim=1)

    def head(self, f, g):
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(torch.cat([f, F.normalize(g, dim=1)], 1))))))


def main():
    b, n = 32, 128
    net = Net()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    images = torch.randint(0, 255, (b, n, n, 3), dtype=torch.uint8)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    g7 = torch.randn(7 * b, 72)
    v, dv = torch.rand(b), torch.randn(b, 6)

    def forward():
        x = (images.permute(0, 3, 1, 2).float() / 255.0 - mean) / std
        f = net.features(x)
        out = net.head(f.repeat(7, 1), g7).view(7, b, 7)
        base = out[0]
        ld = (base[:, 0] - v).pow(2).mean() + 6.0 * (base[:, 1:] - dv).pow(2).mean()
        fd = (out[1:, :, 0].t() - base[:, :1]) / 0.05
        lc = (base[:, 1:] - fd).pow(2).mean()
        return ld + 0.5 * lc

    def step():
        loss = forward()
        opt.zero_grad()
        loss.backward()
        opt.step()

    import sys
    if "--breakdown" in sys.argv:
        tf = tb = ta = 0.0
        for k in range(12):
            t0 = time.perf_counter()
            loss = forward()
            t1 = time.perf_counter()
            opt.zero_grad()
            loss.backward()
            t2 = time.perf_counter()
            opt.step()
            t3 = time.perf_counter()
            if k >= 2:
                tf, tb, ta = tf + t1 - t0, tb + t2 - t1, ta + t3 - t2
        print(f"forward {tf * 100:.1f} ms, backward {tb * 100:.1f} ms, adam {ta * 100:.1f} ms")
        return
    for _ in range(2):
        step()
    times = []
    for _ in range(7):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    times.sort()
    print(f"train_step {times[3] * 1e3:.1f} ms (median of 7) = {b / times[3]:.0f} samples/s")

    net.eval()
    img1 = torch.randint(0, 255, (1, n, n, 3), dtype=torch.uint8)
    g1 = torch.randn(1, 72)
    with torch.no_grad():
        for _ in range(5):
            net.head(net.features((img1.permute(0, 3, 1, 2).float() / 255.0 - mean) / std), g1)
        times = []
        for _ in range(50):
            t = time.perf_counter()
            net.head(net.features((img1.permute(0, 3, 1, 2).float() / 255.0 - mean) / std), g1)
            times.append(time.perf_counter() - t)
    times.sort()
    print(f"infer_global {times[25] * 1e3:.2f} ms (median of 50, batch 1)")


if __name__ == "__main__":
    main()
