"""Load an AUREOLE-R prior checkpoint without Rust or burn: safetensors + NumPy (torch optional).

    python3 checkpoints/load_prior.py checkpoints/prior.safetensors data/floor36-test.safetensors [--torch]

prints the checkpoint's metadata and its BCE / Brier on a ray dataset written by
`aureole datagen`, which must match `aureole eval --checkpoint ... --split test`. With
`--torch` it also evaluates the equivalent torch module and prints its scores and its largest
difference from the NumPy path.
"""
import json
import sys

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file


def load(path):
    tensors = load_file(path)
    with safe_open(path, "np") as f:
        meta = f.metadata()
    layers = []
    k = 0
    while f"net.{k}.weight" in tensors:
        layers.append((tensors[f"net.{k}.weight"], tensors[f"net.{k}.bias"]))  # [out, in], [out]
        k += 2
    return layers, tensors["input.mean"], tensors["input.std"], meta


def predict(layers, mean, std, features):
    """Visibility probabilities for float64 feature rows [n, 16] (PROTOCOL §2 order)."""
    h = (features.astype(np.float32) - mean) / std  # the exact standardisation training used
    for i, (w, b) in enumerate(layers):
        h = h @ w.T + b
        if i < len(layers) - 1:
            h = np.maximum(h, 0.0)
    return 1.0 / (1.0 + np.exp(-h[:, 0]))


def torch_module(layers, mean, std):
    """An equivalent torch module (standardisation folded in front of nn.Sequential)."""
    import torch

    mods = []
    for i, (w, _) in enumerate(layers):
        mods.append(torch.nn.Linear(w.shape[1], w.shape[0]))
        if i < len(layers) - 1:
            mods.append(torch.nn.ReLU())
    net = torch.nn.Sequential(*mods)
    net.load_state_dict({f"{2 * i}.{p}": torch.from_numpy(t.copy()) for i, l in enumerate(layers) for p, t in zip(("weight", "bias"), l)})
    m, s = torch.from_numpy(mean.copy()), torch.from_numpy(std.copy())
    return lambda x: torch.sigmoid(net((x.float() - m) / s))[:, 0]


def scores(p, y):
    pc = np.clip(p, 1e-7, 1 - 1e-7)
    bce = -np.mean(y * np.log(pc) + (1 - y) * np.log(1 - pc))
    return {"rows": int(len(y)), "bce": round(float(bce), 6), "brier": round(float(np.mean((p - y) ** 2)), 6)}


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--torch"]
    layers, mean, std, meta = load(args[0])
    print("architecture", meta["architecture"], "selected epoch", meta["selected_epoch"], "backend", meta["backend"])
    if len(args) > 1:
        d = load_file(args[1])
        p = predict(layers, mean, std, d["features"]).astype(np.float64)
        y = d["label"].astype(np.float64)
        print(json.dumps(scores(p, y)))
        if "--torch" in sys.argv:
            import torch

            with torch.no_grad():
                pt = torch_module(layers, mean, std)(torch.from_numpy(d["features"])).double().numpy()
            print(json.dumps({"torch": scores(pt, y), "max_abs_diff_vs_numpy": float(np.max(np.abs(pt - p)))}))
