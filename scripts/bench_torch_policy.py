#!/usr/bin/env python3
"""PyTorch whole-policy peer of `cgp bench policy`'s DP-VM rows (src/bench_policy.rs).

LeRobot 0.4.4's `DiffusionPolicy` (diffusion_policy's hybrid-image U-Net policy) built at
the sizes of cgp's DP-VM for the DG-5F robot (state 27, action 29, two RGB cameras,
no tactile; T = 16, T_o = 2, T_a = 8; DDPM 100 steps, squaredcos_cap_v2, epsilon; 8 DDIM
steps), at the `paper` or `cpu` profile (policy/profiles/*.toml). The parameter count
must equal the Rust network's exactly (checked; a mismatch exits with status 2):

- paper: torchvision's ResNet-18 with GroupNorm(c/16), one per camera, 180 x 320 images
  cropped to 162 x 288, U-Net 512/1024/2048, step embed 128: 279,106,525 parameters.
- cpu: the same trunk layout at widths 16/32/64/128 with one BasicBlock per stage (built
  here from torchvision's BasicBlock and handed to LeRobot as a `resnet*` backbone, so
  LeRobot's own BatchNorm -> GroupNorm(c/16) swap, spatial softmax and linear layer are
  used), 90 x 160 images average-pooled 2x to 45 x 80 and cropped to 40 x 72, U-Net
  64/128/256, step embed 64: 5,846,845 parameters.

Measures (median ms of N warm runs after warm-ups; the inputs are uint8 HWC images and
float states made outside the timer, as the Rust bench's `RawObs`):

- `train_step`: to float in [-1, 1] (+ the 2x pool), the policy's own loss
  (`DiffusionPolicy.forward`: random crop, encoders, add_noise, U-Net, MSE), backward,
  AdamW(lr 1e-4, betas 0.95/0.999, eps 1e-8, wd 1e-6) step. Batch 8 (paper) / 64 (cpu).
- `replan_bN`: under `torch.inference_mode()`, the same conversion, the observation
  encoding (`DiffusionModel._prepare_global_conditioning`, centre crop) and the 8-step
  DDIM loop (`DiffusionModel.conditional_sample`) for a batch of N windows in one call,
  then the T_a executed rows: what `generate_actions` does, timed in two halves
  (`encode_bN`, `denoise_bN`) like the Rust bench's `encode_secs` / `denoise_secs`.

    PYTHONPATH=/var/tmp/torchdeps OMP_WAIT_POLICY=PASSIVE python3 scripts/bench_torch_policy.py \
        --profile cpu|paper [--threads 1] [--repeats 5] [--measures train,replan] \
        [--batches [1,2,4,8,16]] [--train-batch N] [--out torch_policy.json]

PyTorch and LeRobot are not dependencies of the project; install them into a target
directory (policy/BENCH.md, "Whole-policy PyTorch peer"), never into the system Python.
"""

import argparse
import json
import os
import resource
import statistics
import sys
import time

import torch
from torch import nn
import torch.nn.functional as F
import torchvision
from torchvision.models.resnet import BasicBlock, conv1x1

import lerobot
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

STATE_DIM = 27  # DG-5F: 7 arm + 20 hand
ACTION_DIM = 29  # 9 + 20
CAMERAS = ("agentview", "wristview")
HORIZON, N_OBS_STEPS, N_ACTION_STEPS = 16, 2, 8
DDIM_TIMESTEPS = [84, 72, 60, 48, 36, 24, 12, 0]  # policy/src/diffusion/scheduler.rs

# policy/profiles/{paper,cpu}.toml, and `cgp bench policy`'s DP-VM parameter counts.
PROFILES = {
    "paper": dict(image=(180, 320), downsample=1, crop=(162, 288), backbone="resnet18",
                  widths=(64, 128, 256, 512), blocks=(2, 2, 2, 2), keypoints=32,
                  down_dims=(512, 1024, 2048), step_embed=128, train_batch=8,
                  params=279_106_525),
    "cpu": dict(image=(90, 160), downsample=2, crop=(40, 72), backbone="resnet18_cgp_cpu",
                widths=(16, 32, 64, 128), blocks=(1, 1, 1, 1), keypoints=32,
                down_dims=(64, 128, 256), step_embed=64, train_batch=64,
                params=5_846_845),
}


def group_count(channels):
    """policy/src/vision/resnet18.rs: c/16 when it divides c, else the largest divisor below."""
    target = max(channels // 16, 1)
    return next(g for g in range(target, 0, -1) if channels % g == 0)


class NarrowResNet(nn.Module):
    """torchvision's ResNet layout (7x7/2 stem, BN, ReLU, 3x3/2 max pool, four stages of
    BasicBlocks at strides 1/2/2/2, avgpool, fc) at any stage widths and block counts, as
    cgp's `ResNet18Config`. LeRobot keeps `children()[:-2]` (drops avgpool and fc) and swaps
    every BatchNorm2d for GroupNorm(c // 16), exactly as it does for torchvision's resnet18."""

    def __init__(self, widths, blocks):
        super().__init__()
        self.inplanes = widths[0]
        self.conv1 = nn.Conv2d(3, widths[0], kernel_size=7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(widths[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(kernel_size=3, stride=2, padding=1)
        for i, (width, n) in enumerate(zip(widths, blocks)):
            setattr(self, f"layer{i + 1}", self._make_layer(width, n, 1 if i == 0 else 2))
        self.avgpool = nn.AdaptiveAvgPool2d((1, 1))
        self.fc = nn.Linear(widths[-1], 1000)
        for m in self.modules():  # torchvision's init
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.constant_(m.weight, 1)
                nn.init.constant_(m.bias, 0)

    def _make_layer(self, planes, n, stride):
        downsample = None
        if stride != 1 or self.inplanes != planes:
            downsample = nn.Sequential(conv1x1(self.inplanes, planes, stride), nn.BatchNorm2d(planes))
        layers = [BasicBlock(self.inplanes, planes, stride, downsample)]
        self.inplanes = planes
        layers += [BasicBlock(planes, planes) for _ in range(1, n)]
        return nn.Sequential(*layers)

    def forward(self, x):  # never called by LeRobot (it runs children()[:-2])
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return self.fc(torch.flatten(self.avgpool(x), 1))


# LeRobot builds its backbone as getattr(torchvision.models, config.vision_backbone)(weights=...)
# and insists the name starts with "resnet".
torchvision.models.resnet18_cgp_cpu = lambda weights=None: NarrowResNet(
    PROFILES["cpu"]["widths"], PROFILES["cpu"]["blocks"])


def build_policy(p, device):
    h, w = p["image"]
    d = p["downsample"]
    image_shape = (3, h // d, w // d)  # what the encoders are given, after the pool
    inputs = {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(STATE_DIM,))}
    for cam in CAMERAS:
        inputs[f"observation.images.{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=image_shape)
    config = DiffusionConfig(
        device=device,
        n_obs_steps=N_OBS_STEPS, horizon=HORIZON, n_action_steps=N_ACTION_STEPS,
        input_features=inputs,
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(ACTION_DIM,))},
        vision_backbone=p["backbone"], pretrained_backbone_weights=None, use_group_norm=True,
        use_separate_rgb_encoder_per_camera=True,
        spatial_softmax_num_keypoints=p["keypoints"],
        crop_shape=p["crop"], crop_is_random=True,
        down_dims=p["down_dims"], kernel_size=5, n_groups=8,
        diffusion_step_embed_dim=p["step_embed"], use_film_scale_modulation=True,
        noise_scheduler_type="DDIM", num_train_timesteps=100,
        beta_schedule="squaredcos_cap_v2", prediction_type="epsilon",
        clip_sample=True, clip_sample_range=1.0, num_inference_steps=8,
    )
    policy = DiffusionPolicy(config).to(device)
    # The trunk must be cgp's: GroupNorm groups by cgp's rule, widths as the profile's.
    for enc in policy.diffusion.rgb_encoder:
        for m in enc.backbone.modules():
            assert not isinstance(m, nn.BatchNorm2d)
            if isinstance(m, nn.GroupNorm):
                assert m.num_groups == group_count(m.num_channels), m
    sched = policy.diffusion.noise_scheduler
    sched.set_timesteps(policy.diffusion.num_inference_steps)
    assert [int(t) for t in sched.timesteps] == DDIM_TIMESTEPS, sched.timesteps
    return policy


def raw_obs(p, batch, seed):
    """Synthetic observation windows as the Rust bench's raw_obs: uint8 [B, T_o, H, W, 3]
    per camera, float [B, T_o, 27] states."""
    g = torch.Generator().manual_seed(seed)
    h, w = p["image"]
    images = [torch.randint(0, 256, (batch, N_OBS_STEPS, h, w, 3), dtype=torch.uint8, generator=g)
              for _ in CAMERAS]
    state = torch.rand(batch, N_OBS_STEPS, STATE_DIM, generator=g) - 0.5
    return images, state


def obs_batch(p, images, state, device):
    """ImagePipeline::obs_batch: to CHW float, 2x average pool (cpu profile), to [-1, 1].
    The crop (random in training, centre at inference) is LeRobot's, inside its encoder."""
    batch = {"observation.state": state.to(device)}
    d = p["downsample"]
    for cam, u8 in zip(CAMERAS, images):
        b, t, h, w, _ = u8.shape
        x = u8.to(device).permute(0, 1, 4, 2, 3).reshape(b * t, 3, h, w).float()
        if d > 1:
            x = F.avg_pool2d(x, d)
        x = x.mul_(2.0 / 255.0).sub_(1.0)
        batch[f"observation.images.{cam}"] = x.reshape(b, t, 3, h // d, w // d)
    return batch


def sync(device):
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def median_ms(warmup, repeats, f):
    for _ in range(warmup):
        f()
    runs = [f() for _ in range(repeats)]
    return statistics.median(runs)


def bench_train(policy, p, batch_size, warmup, repeats, device):
    policy.train()
    opt = torch.optim.AdamW(policy.get_optim_params(), lr=1e-4, betas=(0.95, 0.999), eps=1e-8,
                            weight_decay=1e-6)
    images, state = raw_obs(p, batch_size, 3)
    action = (torch.rand(batch_size, HORIZON, ACTION_DIM) * 2 - 1).to(device)
    is_pad = torch.zeros(batch_size, HORIZON, dtype=torch.bool, device=device)

    def step():
        start = time.perf_counter()
        batch = obs_batch(p, images, state, device)
        batch["action"] = action
        batch["action_is_pad"] = is_pad
        loss, _ = policy.forward(batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sync(device)
        return (time.perf_counter() - start) * 1e3

    out = median_ms(warmup, repeats, step)
    del opt
    return out


def bench_replan(policy, p, batch_size, warmup, repeats, device):
    policy.eval()
    model = policy.diffusion
    images, state = raw_obs(p, batch_size, batch_size)
    start_row = N_OBS_STEPS - 1
    times = []

    def replan():
        with torch.inference_mode():
            t0 = time.perf_counter()
            batch = obs_batch(p, images, state, device)
            batch["observation.images"] = torch.stack(
                [batch[f"observation.images.{cam}"] for cam in CAMERAS], dim=-4)
            cond = model._prepare_global_conditioning(batch)
            sync(device)
            t1 = time.perf_counter()
            actions = model.conditional_sample(batch_size, global_cond=cond)
            actions = actions[:, start_row:start_row + N_ACTION_STEPS].cpu()
            t2 = time.perf_counter()
        times.append(((t2 - t0) * 1e3, (t1 - t0) * 1e3, (t2 - t1) * 1e3))
        return (t2 - t0) * 1e3

    for _ in range(warmup):
        replan()
    del times[:]
    for _ in range(repeats):
        replan()
    total, encode, denoise = (statistics.median(col) for col in zip(*times))
    return total, encode, denoise


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", choices=sorted(PROFILES), default="cpu")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per measure (median)")
    ap.add_argument("--train-steps", type=int, help="timed training steps (default: --repeats)")
    ap.add_argument("--warmup", type=int, default=1, help="untimed runs first (cgp bench: 1)")
    ap.add_argument("--measures", default="train,replan",
                    help="comma-separated: train, replan; 'params' only builds and counts")
    ap.add_argument("--batches", nargs="?", const="1,2,4,8,16", default="1,8",
                    help="replanning batch sizes (default 1,8; bare --batches: 1,2,4,8,16)")
    ap.add_argument("--train-batch", type=int, help="training batch (default: paper 8, cpu 64)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out")
    args = ap.parse_args()
    measures = {m for m in args.measures.split(",") if m}
    unknown = measures - {"train", "replan", "params"}
    if unknown:
        ap.error(f"unknown measures {sorted(unknown)}")
    batches = [int(b) for b in args.batches.split(",")]
    p = PROFILES[args.profile]
    train_batch = args.train_batch or p["train_batch"]

    # On a shared, loaded machine OpenMP spin-waiting makes torch 10-20x slower; run
    # with OMP_WAIT_POLICY=PASSIVE (see policy/BENCH.md).
    if os.environ.get("OMP_WAIT_POLICY", "").upper() != "PASSIVE":
        print("note: OMP_WAIT_POLICY is not PASSIVE; on a loaded machine torch can be 10-20x "
              "slower", file=sys.stderr)
    torch.set_num_threads(args.threads)
    torch.set_num_interop_threads(1)
    torch.manual_seed(0)

    policy = build_policy(p, args.device)
    params = sum(q.numel() for q in policy.parameters())
    match = params == p["params"]
    print(f"torch {torch.__version__}, lerobot {lerobot.__version__}, {torch.get_num_threads()} "
          f"threads, profile {args.profile}: {params:,} parameters "
          f"({'= cgp' if match else 'cgp has %s' % format(p['params'], ',')}), "
          f"median of {args.repeats} warm runs after {args.warmup}")
    if not match:
        print(f"error: parameter count {params:,} != cgp's {p['params']:,}", file=sys.stderr)

    results = {"profile": args.profile, "method": "dp-vm", "torch": torch.__version__,
               "lerobot": lerobot.__version__, "threads": args.threads, "device": args.device,
               "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"), "params": params,
               "params_cgp": p["params"], "params_match": match,
               "repeats": args.repeats, "warmup": args.warmup}
    if "replan" in measures:
        for b in batches:
            total, encode, denoise = bench_replan(policy, p, b, args.warmup, args.repeats, args.device)
            results[f"replan_b{b}"], results[f"encode_b{b}"], results[f"denoise_b{b}"] = \
                total, encode, denoise
            print(f"{args.profile:<6} replan_b{b:<3} {total:>10.1f} ms  "
                  f"(encode {encode:.1f}, DDIM-8 {denoise:.1f})", flush=True)
    if "train" in measures:
        steps = args.train_steps or args.repeats
        t = bench_train(policy, p, train_batch, args.warmup, steps, args.device)
        results["train_batch"] = train_batch
        results["train_steps"] = steps
        results["train_step"] = t
        print(f"{args.profile:<6} train_b{train_batch:<4} {t:>10.1f} ms", flush=True)
    results["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)
    return 0 if match else 2


if __name__ == "__main__":
    sys.exit(main())
