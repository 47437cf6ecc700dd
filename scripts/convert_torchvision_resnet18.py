#!/usr/bin/env python3
"""Converts torchvision ResNet18 weights to the safetensors file `clf train --pretrained` takes.

clf downloads nothing at run time. Point this script at weights you already have, e.g. the
ImageNet checkpoint `resnet18-f37072fd.pth` from torchvision's model zoo:

    .deps/venv/bin/python scripts/convert_torchvision_resnet18.py resnet18-f37072fd.pth resnet18.safetensors

With `--random` it writes a randomly initialised torchvision ResNet18 instead, plus a test
input and torchvision's normalised 512-feature output for it (`--check FILE`), which clf's
tests use to show its trunk computes exactly what torchvision's does.
"""
import argparse

import torch
import torchvision
from safetensors.torch import save_file


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("weights", nargs="?", help="torchvision state dict (.pth)")
    ap.add_argument("out", help="output .safetensors")
    ap.add_argument("--random", action="store_true", help="random initialisation (seed 0)")
    ap.add_argument("--check", help="also write a test input and torchvision's features here")
    args = ap.parse_args()
    torch.manual_seed(0)
    model = torchvision.models.resnet18()
    if not args.random:
        model.load_state_dict(torch.load(args.weights, map_location="cpu", weights_only=True))
    state = {k: v.contiguous() for k, v in model.state_dict().items() if not k.startswith("fc.") and not k.endswith("num_batches_tracked")}
    save_file(state, args.out)
    if args.check:
        model.eval()
        x = torch.randn(2, 3, 64, 64)
        trunk = torch.nn.Sequential(*list(model.children())[:-1])
        with torch.no_grad():
            f = torch.nn.functional.normalize(trunk(x).flatten(1), dim=1)
        save_file({"input": x.contiguous(), "features": f.contiguous()}, args.check)
    print(f"wrote {len(state)} tensors to {args.out}")


if __name__ == "__main__":
    main()
