"""Ablation for two parts: a network from the two parts' spectra straight to the body's code (trained
on the wide world's completion rows of its 1,000 training identities, targets the codes of their
rest-pose bodies under the shipped decoder), against the shipped road (the completion model, then the
decoder's network; no refinement in either), on the `val` group's completion rows.

    cd python_train && PYTHONPATH=. python experiments/reconstruct/direct_parts.py

Measured 2026-12-24: direct 61.5 mm mean vertex error after 150 epochs (68.1 at 25), completion then
network 65.9 mm. A few millimetres, and far from the mean body's half (52.7 mm): what two parts' spectra
say about the body is the limit, not the road; the shipped road (which also serves one complete shape)
stays.
"""
import numpy as np, torch, time
from pathlib import Path
from specunion_train.data import load_split
from specunion_train.reconstruct import load_run, load_group, codes_of, decode, vertex_error, shipped_basis, code_of
torch.set_num_threads(1); torch.manual_seed(0)
d = load_run(Path("runs/reconstruct")); tr = load_group(Path("data/bodies"), "train"); va = load_group(Path("data/bodies"), "val")
mean, basis, sd = d["mean"], d["basis"], d["sd"]
ct = load_split("data/world", "complete_train"); cv = load_split("data/world", "val/complete")
y_all = codes_of(tr["vertices"][:1000], mean, basis, sd)
def feats(a, b):
    return np.log(np.maximum(a, 1e-9)), np.log(np.maximum(b, 1e-9))
fa, fb = feats(ct["lam_a"], ct["lam_b"]); y = y_all[ct["meta"][:,0]]
m = np.concatenate([fa, fb]).mean(0); s = np.concatenate([fa, fb]).std(0)
A = torch.tensor((fa-m)/s, dtype=torch.float32); B = torch.tensor((fb-m)/s, dtype=torch.float32); Y = torch.tensor(y, dtype=torch.float32)
va_a, va_b = feats(cv["lam_a"], cv["lam_b"]); VA = torch.tensor((va_a-m)/s, dtype=torch.float32); VB = torch.tensor((va_b-m)/s, dtype=torch.float32)
vid = cv["meta"][:,0] - 100000; vtruth = va["vertices"][vid].astype(np.float64)
w = torch.tensor(sd**2/(sd**2).sum(), dtype=torch.float32)
class Net(torch.nn.Module):
    def __init__(s):
        super().__init__(); s.g = torch.nn.Sequential(torch.nn.Linear(40,256), torch.nn.GELU(), torch.nn.Dropout(0.1), torch.nn.Linear(256,256), torch.nn.GELU(), torch.nn.Dropout(0.1)); s.h = torch.nn.Sequential(torch.nn.Linear(256,256), torch.nn.GELU(), torch.nn.Linear(256,48))
    def forward(s, a, b): return s.h(s.g(torch.cat([a,b],1)) + s.g(torch.cat([b,a],1)))
net = Net(); opt = torch.optim.AdamW(net.parameters(), 2e-3, weight_decay=1e-4)
E=150; sched = torch.optim.lr_scheduler.OneCycleLR(opt, 2e-3, total_steps=E*(-(-len(A)//128)))
t=time.time()
for e in range(E):
    net.train(); perm = torch.randperm(len(A))
    for i in range(0, len(A), 128):
        idx = perm[i:i+128]; loss = (((net(A[idx],B[idx])-Y[idx])**2)*w).sum(1).mean()
        opt.zero_grad(); loss.backward(); opt.step(); sched.step()
    if e % 25 == 24 or e == E-1:
        net.eval()
        with torch.no_grad(): c = net(VA, VB).double().numpy()
        v = decode(c, mean, shipped_basis(d), sd)
        print(e+1, "val direct mm", round(1000*vertex_error(v, vtruth).mean(),1), round(time.time()-t), flush=True)
# completion-then-decode baseline on the same rows (python, no refinement)
from specunion_train.train import load_model
from specunion_train.evaluate import predict
comp = load_model("runs/joint_complete_do10_e100/model.pt")[0]
lam = predict(comp, cv["lam_a"], cv["lam_b"])
v2 = decode(code_of(d, lam), mean, shipped_basis(d), sd)
print("completion then network, mm", round(1000*vertex_error(v2, vtruth).mean(),1))
