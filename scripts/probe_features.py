"""How learnable are a clf dataset's labels from *exact* features, no image? An MLP (512-512,
Adam 1e-3, batch 64, standardised labels) on the held-out split by scene hash, for inputs:

  theta     sin θ, cos θ
  tool      + the tool pose from the forward kinematics (R, p)
  pose      + the goal cube's pose in the base frame (x, y, cos 4ψ, sin 4ψ)
  poseharm  pose + cos 4ψ_tool, sin 4ψ_tool (clf's model.tool_yaw_harmonics)
  rel       tool + the cube relative to the tool (dx, dy, cos 4Δψ, sin 4Δψ)

If `pose` stays on the θ-only plateau while `rel` and `poseharm` do not, the difficulty is
combining the cube's yaw with the tool's, not seeing the cube (docs/ablations.md "What makes the networks
see"). The forward kinematics is written here from the UR5 DH parameters of models/ur5.urdf,
independently of clf.

Usage: python probe_features.py DATASET_DIR [EPOCHS] [INPUTS...]   (numpy, torch, safetensors)"""
import glob, sys, time
import numpy as np, torch
from safetensors.numpy import load_file

torch.set_num_threads(1); torch.manual_seed(0)
epochs = int(sys.argv[2]) if len(sys.argv) > 2 else 5
inputs = sys.argv[3:] or ["theta", "pose", "poseharm", "rel"]
th, V, dV, sc, cube = [], [], [], [], []
for f in sorted(glob.glob(sys.argv[1] + "/shard-*.safetensors")):
    d = load_file(f)
    n = len(d["V_eta"])
    cube.append(d["cubes"][np.arange(n), d["cube"]])  # the goal's cube: x, y, yaw, present
    th.append(d["theta"]); V.append(d["V_eta"]); dV.append(d["dV"]); sc.append(d["scene_index"])
th, V, dV, sc, cube = map(np.concatenate, (th, V, dV, sc, cube))
th = th.astype(np.float64)

# UR5 DH (models/ur5.urdf); base_link is the DH base turned by π about z; {H} is 0.225 m
# along the flange's z with the flange's axes.
A = [0, -0.425, -0.39225, 0, 0, 0]
D = [0.089159, 0, 0, 0.10915, 0.09465, 0.0823]
ALPHA = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]


def tool_pose(t):
    n = len(t)
    T = np.tile(np.eye(4), (n, 1, 1)); T[:, 0, 0] = T[:, 1, 1] = -1
    for i in range(6):
        c, s = np.cos(t[:, i]), np.sin(t[:, i]); ca, sa = np.cos(ALPHA[i]), np.sin(ALPHA[i])
        M = np.zeros((n, 4, 4))
        M[:, 0] = np.stack([c, -s * ca, s * sa, A[i] * c], 1)
        M[:, 1] = np.stack([s, c * ca, -c * sa, A[i] * s], 1)
        M[:, 2, 1:] = [sa, ca, D[i]]; M[:, 3, 3] = 1
        T = T @ M
    H = np.eye(4); H[2, 3] = 0.225
    return T @ H


T = tool_pose(th)
R, p = T[:, :3, :3], T[:, :3, 3]
psi_tool = np.arctan2(R[:, 1, 0], R[:, 0, 0])
tool = [np.sin(th), np.cos(th), R.reshape(-1, 9), 5 * p]
yaw4 = 4 * cube[:, 2]
feats = {
    "theta": [np.sin(th), np.cos(th)],
    "tool": tool,
    "pose": tool + [np.stack([10 * cube[:, 0], 10 * cube[:, 1], np.cos(yaw4), np.sin(yaw4)], 1)],
    "poseharm": tool + [np.stack([np.cos(4 * psi_tool), np.sin(4 * psi_tool)], 1),
                        np.stack([10 * cube[:, 0], 10 * cube[:, 1], np.cos(yaw4), np.sin(yaw4)], 1)],
    "rel": tool + [np.stack([10 * (cube[:, 0] - p[:, 0]), 10 * (cube[:, 1] - p[:, 1]),
                             np.cos(yaw4 - 4 * psi_tool), np.sin(yaw4 - 4 * psi_tool)], 1)],
}
ev = (sc * 2654435761 % 10) == 0  # a fixed hash of the scene index, not clf's own split
tr = ~ev
Y = torch.tensor(np.concatenate([V[:, None], dV], 1), dtype=torch.float32)
mu, sd = Y[tr].mean(0), Y[tr].std(0)
for name in inputs:
    X = torch.tensor(np.concatenate(feats[name], 1), dtype=torch.float32)
    net = torch.nn.Sequential(torch.nn.Linear(X.shape[1], 512), torch.nn.ReLU(),
                              torch.nn.Linear(512, 512), torch.nn.ReLU(), torch.nn.Linear(512, 7))
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    Xt, Yt = X[tr], (Y[tr] - mu) / sd
    t0 = time.time()
    for ep in range(epochs):
        perm = torch.randperm(len(Xt))
        for i in range(0, len(Xt), 64):
            j = perm[i:i + 64]
            loss = ((net(Xt[j]) - Yt[j]) ** 2).mean()
            opt.zero_grad(); loss.backward(); opt.step()
        with torch.no_grad():
            q = net(X[ev]) * sd + mu
        rv = ((q[:, 0] - Y[ev, 0]) ** 2).mean().sqrt().item()
        rd = ((q[:, 1:] - Y[ev, 1:]) ** 2).mean().sqrt().item()
        print(f"{name} epoch {ep + 1}: held-out RMSE V {rv:.3f}, dV {rd:.3f} ({time.time() - t0:.0f} s)", flush=True)
