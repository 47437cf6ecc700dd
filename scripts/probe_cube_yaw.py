"""Can a plain CNN see the goal cube's 4-fold yaw (cos 4ψ, sin 4ψ) in a clf dataset's views?
The 5-layer CNN of shared/probes/cnn_probe.py at half the dataset's resolution, trained on
the yaw alone; NORM is "plain", "l2" (features L2-normalised before the head, as clf's f̃)
or "bnl2" (batch norm, then L2). Prints the held-out MSE every 100 steps (a constant
predictor scores 0.5).

DOWN (default 2) is the downsampling factor of the views (1: the dataset's own resolution);
SINGLE = 1 keeps only the scenes with one cube (in a global view the network must otherwise
also find which cube is the goal). ARCH (default "cnn") is the network: "cnn" the 5-layer
CNN, "resnet" clf's trunk (torchvision's ResNet18 at quarter width: 16–128 channels, 7 × 7
stride-2 stem and stride-2 max-pool) with the same head, "resnet-nopool" that trunk without
the stem's max-pool (each later map 2× larger each way, ≈ 4× the cost).

Usage: python probe_cube_yaw.py DATASET_DIR SHARDS EPOCHS NORM [DOWN [SINGLE [ARCH]]]
       (numpy, torch, torchvision, safetensors)"""
import glob, sys, time
import numpy as np, torch, torch.nn as nn
from safetensors.numpy import load_file

torch.manual_seed(0)
files = sorted(glob.glob(sys.argv[1] + "/shard-*.safetensors"))[:int(sys.argv[2])]
epochs, norm = int(sys.argv[3]), sys.argv[4]
down = int(sys.argv[5]) if len(sys.argv) > 5 else 2
single = len(sys.argv) > 6 and sys.argv[6] == "1"
arch = sys.argv[7] if len(sys.argv) > 7 else "cnn"
torch.set_num_threads(2 if arch != "cnn" else 1)
I, Y, sc = [], [], []
for f in files:
    d = load_file(f)
    keep = d["cubes"][:, :, 3].sum(1) == 1 if single else np.ones(len(d["cube"]), bool)
    d = {k: v[keep] for k, v in d.items()}
    n, s = d["images"].shape[:2]
    c = d["cubes"][np.arange(n), d["cube"]]
    I.append(d["images"].astype(np.float32).reshape(n, s // down, down, s // down, down, 3).mean((2, 4)).astype(np.uint8))
    Y.append(np.stack([np.cos(4 * c[:, 2]), np.sin(4 * c[:, 2])], 1)); sc.append(d["scene_index"])
I, Y, sc = map(np.concatenate, (I, Y, sc))
ev = (sc * 2654435761 % 10) == 0
X = torch.tensor(I).permute(0, 3, 1, 2).contiguous()
Y = torch.tensor(Y, dtype=torch.float32)


class L2(nn.Module):
    def forward(self, x):
        return x / x.norm(dim=1, keepdim=True).clamp_min(1e-12)


def block(i, o):
    return nn.Sequential(nn.Conv2d(i, o, 3, padding=1, bias=False), nn.BatchNorm2d(o), nn.ReLU())


mid = {"plain": [], "l2": [L2()], "bnl2": [nn.BatchNorm1d(128), L2()]}[norm]
head = [nn.AdaptiveAvgPool2d(1), nn.Flatten(), *mid, nn.Linear(128, 256), nn.ReLU(), nn.Linear(256, 2)]
if arch == "cnn":
    net = nn.Sequential(block(3, 32), nn.MaxPool2d(2), block(32, 64), nn.MaxPool2d(2), block(64, 96),
                        nn.MaxPool2d(2), block(96, 128), nn.MaxPool2d(2), block(128, 128), *head)
else:
    import torchvision
    # Quarter width: rebuild with 16 channels in the first stage, as clf's trunk.
    class Quarter(torchvision.models.resnet.ResNet):
        def __init__(self):
            nn.Module.__init__(self)
            self._norm_layer, self.inplanes, self.dilation, self.groups, self.base_width = nn.BatchNorm2d, 16, 1, 1, 64
            self.conv1 = nn.Conv2d(3, 16, 7, 2, 3, bias=False); self.bn1 = nn.BatchNorm2d(16); self.relu = nn.ReLU()
            self.maxpool = nn.MaxPool2d(3, 2, 1) if arch == "resnet" else nn.Identity()
            B = torchvision.models.resnet.BasicBlock
            self.layer1 = self._make_layer(B, 16, 2); self.layer2 = self._make_layer(B, 32, 2, stride=2)
            self.layer3 = self._make_layer(B, 64, 2, stride=2); self.layer4 = self._make_layer(B, 128, 2, stride=2)
        def forward(self, x):
            x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
            return self.layer4(self.layer3(self.layer2(self.layer1(x))))
    net = nn.Sequential(Quarter(), *head)
opt = torch.optim.Adam(net.parameters(), 1e-3)
idx = np.where(~ev)[0]
e = torch.tensor(np.where(ev)[0])
t0, step = time.time(), 0
for ep in range(epochs):
    np.random.shuffle(idx)
    for i in range(0, len(idx), 64):
        net.train()
        j = torch.tensor(idx[i:i + 64])
        loss = (net(X[j].float() / 255 - 0.5) - Y[j]).pow(2).mean()
        opt.zero_grad(); loss.backward(); opt.step(); step += 1
        if step % 100 == 0:
            net.eval()
            with torch.no_grad():
                P = net(X[e].float() / 255 - 0.5)
            print(f"{norm} step {step}: held-out MSE {(P - Y[e]).pow(2).mean():.3f} ({time.time() - t0:.0f} s)", flush=True)
