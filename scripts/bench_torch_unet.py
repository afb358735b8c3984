#!/usr/bin/env python3
"""PyTorch CPU reference for policy/examples/bench_unet.rs.

diffusion_policy's ConditionalUnet1D (diffusion_policy/model/diffusion/
conditional_unet1d.py, cond_predict_scale=True, no local condition) re-implemented
layer for layer at the sizes of cgp's ConditionalUnet1dConfig, timed like the Rust
harness: one DDPM training step at batch 64 (noise, add_noise, forward, MSE, backward,
AdamW) and the 8-step DDIM loop at batch 1 and 8, median ms over warm runs.

    PYTHONPATH=/var/tmp/torchdeps python3 scripts/bench_torch_unet.py \
        [--threads 2] [--iters 10] [--only NAME] [--out torch.json]

PyTorch is not a dependency of the project; install it into a target directory
(`python3 -m pip install --target /var/tmp/torchdeps torch`), never into the system Python.
"""

import argparse
import json
import math
import statistics
import time

import torch
from torch import nn
import torch.nn.functional as F

HORIZON = 16  # T, the paper's prediction horizon
TRAIN_BATCH = 64  # diffusion_policy's batch size

# Same sizes as sizes() in policy/examples/bench_unet.rs.
SIZES = {
    # cpu profile: Y = 27 state + 32 latent; cond = T_o=2 x (2 cams x 64 + 64 tactile + 27 state)
    "cpu": dict(input_dim=59, global_cond_dim=2 * (2 * 64 + 64 + 27), step_embed_dim=128,
                down_dims=[128, 256, 512]),
    # the ~6.2M-parameter probe
    "probe6m": dict(input_dim=59, global_cond_dim=2 * (2 * 64 + 64 + 27), step_embed_dim=128,
                    down_dims=[64, 128, 256]),
}


class SinusoidalPosEmb(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.dim = dim

    def forward(self, x):
        half = self.dim // 2
        scale = math.log(10000) / (half - 1)
        freqs = torch.exp(torch.arange(half, device=x.device) * -scale)
        args = x[:, None] * freqs[None, :]
        return torch.cat((args.sin(), args.cos()), dim=-1)


class Conv1dBlock(nn.Module):
    def __init__(self, cin, cout, k, groups=8):
        super().__init__()
        self.block = nn.Sequential(nn.Conv1d(cin, cout, k, padding=k // 2),
                                   nn.GroupNorm(groups, cout), nn.Mish())

    def forward(self, x):
        return self.block(x)


class ConditionalResidualBlock1D(nn.Module):
    def __init__(self, cin, cout, cond_dim, k=5, groups=8):
        super().__init__()
        self.blocks = nn.ModuleList([Conv1dBlock(cin, cout, k, groups),
                                     Conv1dBlock(cout, cout, k, groups)])
        self.out_channels = cout
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * cout))
        self.residual_conv = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x, cond):
        out = self.blocks[0](x)
        embed = self.cond_encoder(cond).reshape(cond.shape[0], 2, self.out_channels, 1)
        out = embed[:, 0] * out + embed[:, 1]
        out = self.blocks[1](out)
        return out + self.residual_conv(x)


class ConditionalUnet1D(nn.Module):
    def __init__(self, input_dim, global_cond_dim, step_embed_dim=256,
                 down_dims=(256, 512, 1024), kernel_size=5, n_groups=8):
        super().__init__()
        all_dims = [input_dim] + list(down_dims)
        start = down_dims[0]
        dsed = step_embed_dim
        self.step_encoder = nn.Sequential(SinusoidalPosEmb(dsed), nn.Linear(dsed, 4 * dsed),
                                          nn.Mish(), nn.Linear(4 * dsed, dsed))
        cond_dim = dsed + global_cond_dim
        in_out = list(zip(all_dims[:-1], all_dims[1:]))
        res = lambda a, b: ConditionalResidualBlock1D(a, b, cond_dim, kernel_size, n_groups)
        mid = all_dims[-1]
        self.mid_modules = nn.ModuleList([res(mid, mid), res(mid, mid)])
        self.down_modules = nn.ModuleList()
        for i, (a, b) in enumerate(in_out):
            last = i >= len(in_out) - 1
            self.down_modules.append(nn.ModuleList([
                res(a, b), res(b, b), nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity()]))
        self.up_modules = nn.ModuleList()
        for i, (a, b) in enumerate(reversed(in_out[1:])):
            last = i >= len(in_out) - 1
            self.up_modules.append(nn.ModuleList([
                res(2 * b, a), res(a, a), nn.ConvTranspose1d(a, a, 4, 2, 1) if not last else nn.Identity()]))
        self.final_conv = nn.Sequential(Conv1dBlock(start, start, kernel_size, n_groups),
                                        nn.Conv1d(start, input_dim, 1))

    def forward(self, sample, timestep, global_cond):
        x = sample.moveaxis(-1, -2)
        cond = torch.cat([self.step_encoder(timestep), global_cond], dim=-1)
        h = []
        for r1, r2, down in self.down_modules:
            x = r2(r1(x, cond), cond)
            h.append(x)
            x = down(x)
        for m in self.mid_modules:
            x = m(x, cond)
        for r1, r2, up in self.up_modules:
            x = torch.cat((x, h.pop()), dim=1)
            x = r2(r1(x, cond), cond)
            x = up(x)
        return self.final_conv(x).moveaxis(-1, -2)


def alphas_cumprod(steps=100):
    """squaredcos_cap_v2, as policy/src/diffusion/scheduler.rs."""
    ab = lambda t: math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2
    betas = [min(1 - ab((i + 1) / steps) / ab(i / steps), 0.999) for i in range(steps)]
    out, acc = [], 1.0
    for b in betas:
        acc *= 1 - b
        out.append(acc)
    return out


AB = alphas_cumprod()
TIMESTEPS = [84, 72, 60, 48, 36, 24, 12, 0]


def ddim_step(eps, t, x):
    ab_t = AB[t]
    ab_prev = AB[t - 12] if t >= 12 else 1.0
    x0 = ((x - eps * math.sqrt(1 - ab_t)) * (1 / math.sqrt(ab_t))).clamp(-1, 1)
    return x0 * math.sqrt(ab_prev) + eps * math.sqrt(1 - ab_prev)


def time_ms(warmup, iters, f):
    for _ in range(warmup):
        f()
    runs = []
    for _ in range(iters):
        start = time.perf_counter()
        f()
        runs.append((time.perf_counter() - start) * 1e3)
    return statistics.median(runs)


def bench(size, iters):
    torch.manual_seed(0)
    net = ConditionalUnet1D(**size)
    params = sum(p.numel() for p in net.parameters())
    opt = torch.optim.AdamW(net.parameters(), lr=1e-4, betas=(0.95, 0.999), weight_decay=1e-6)
    n, d, c = TRAIN_BATCH, size["input_dim"], size["global_cond_dim"]
    x0 = torch.rand(n, HORIZON, d) * 2 - 1
    cond = torch.randn(n, c)
    t = torch.tensor([(i * 37) % 100 for i in range(n)])
    ab = torch.tensor(AB, dtype=torch.float32)[t].reshape(n, 1, 1)

    def train():
        eps = torch.randn(n, HORIZON, d)
        xt = x0 * ab.sqrt() + eps * (1 - ab).sqrt()
        loss = F.mse_loss(net(xt, t.float(), cond), eps)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    out = {"params": params, "train_b64": time_ms(2, iters, train)}
    net.eval()
    for b in (1, 8):
        cb = torch.randn(b, c)

        def ddim():
            with torch.inference_mode():
                x = torch.randn(b, HORIZON, d)
                for ts in TIMESTEPS:
                    eps = net(x, torch.full((b,), float(ts)), cb)
                    x = ddim_step(eps, ts, x)

        out[f"ddim8_b{b}"] = time_ms(2, iters, ddim)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--only")
    ap.add_argument("--out")
    args = ap.parse_args()
    # On a shared, loaded machine OpenMP spin-waiting makes torch 10-20x slower; run
    # with OMP_WAIT_POLICY=PASSIVE (see policy/BENCH.md).
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, horizon {HORIZON}, "
          f"median of {args.iters} warm runs")
    results = {"torch": torch.__version__, "threads": args.threads}
    for name, size in SIZES.items():
        if args.only and args.only != name:
            continue
        r = bench(size, args.iters)
        results[name] = r
        for k in ("train_b64", "ddim8_b1", "ddim8_b8"):
            print(f"{name:<9} {r['params']:>9} {k:<10} {r[k]:>10.2f} ms")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
