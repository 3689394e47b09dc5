"""Speech: MFCC + keyword-CNN inference throughput and training-step time, JAX vs PyTorch.

The same two networks (Honk's ``cnn-trad-pool2`` and ``res8-narrow``) run in PyTorch with
the JAX model's weights copied in, and the outputs are checked to agree before anything
is timed. The PyTorch front end is the same MFCC (``torch.stft`` + the same filterbank
and DCT matrices). The FLOP floor is the networks' convolution/matmul FLOPs divided by the
device's measured dense-matmul rate (a large float32 matrix product in the same run).

    python benchmarks/speech.py --quick     # this CPU, a few minutes
    python benchmarks/speech.py --full      # a CUDA GPU, batch 1 ... 4096
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
import torch
from _common import median_time, parser, write

from jaxintent import speech
from jaxintent.speech import _train
from jaxintent.speech._augment import Augmentation

PRESETS = {
    "quick": {"batches": (1, 16, 256), "train_batches": (64,), "repeat": 5},
    "full": {"batches": (1, 16, 256, 1024, 4096), "train_batches": (64, 256), "repeat": 20},
}
NUM_LABELS = 11  # silence, unknown, 9 keywords


# --- the PyTorch twin ------------------------------------------------------------------


class TorchMfcc(torch.nn.Module):
    """``jaxintent.speech.mfcc`` in PyTorch: same window, filterbank and DCT."""

    def __init__(self):
        super().__init__()
        self.register_buffer("window", torch.hann_window(480, periodic=True))
        self.register_buffer("mel", torch.tensor(speech.mel_filterbank().T, dtype=torch.float32))
        self.register_buffer("dct", torch.tensor(speech.dct_matrix().T, dtype=torch.float32))

    def forward(self, x):  # [B, T] -> [B, frames, 40]
        spec = torch.stft(x, 480, 160, window=self.window, center=True, pad_mode="constant",
                          return_complex=True)
        mel = (spec.real ** 2 + spec.imag ** 2).transpose(1, 2) @ self.mel
        return torch.where(mel > 0, torch.log(torch.where(mel > 0, mel, 1.0)), 0.0) @ self.dct


class TorchCnnTradPool2(torch.nn.Module):
    """Honk's ``SpeechModel`` with the cnn-trad-pool2 (TF variant) config."""

    def __init__(self, num_labels):
        super().__init__()
        self.conv1 = torch.nn.Conv2d(1, 64, (20, 8))
        self.conv2 = torch.nn.Conv2d(64, 64, (10, 4))
        self.output = torch.nn.Linear(32 * 13 * 64, num_labels)
        self.dropout = torch.nn.Dropout(0.5)

    def forward(self, x):
        x = torch.nn.functional.max_pool2d(self.dropout(torch.relu(self.conv1(x[:, None]))), 2)
        x = self.dropout(torch.relu(self.conv2(x)))
        return self.output(x.flatten(1))


class TorchRes8(torch.nn.Module):
    """Honk's ``SpeechResModel`` with the res8-narrow config."""

    def __init__(self, num_labels, maps=19, layers=6):
        super().__init__()
        self.convs = torch.nn.ModuleList(
            [torch.nn.Conv2d(1, maps, 3, padding=1, bias=False)]
            + [torch.nn.Conv2d(maps, maps, 3, padding=1, bias=False) for _ in range(layers)])
        self.bns = torch.nn.ModuleList([torch.nn.BatchNorm2d(maps, affine=False)
                                        for _ in range(layers)])
        self.output = torch.nn.Linear(maps, num_labels)

    def forward(self, x):
        x = torch.nn.functional.avg_pool2d(torch.relu(self.convs[0](x[:, None])), (4, 3))
        residual = x
        for i in range(1, len(self.convs)):
            x = torch.relu(self.convs[i](x))
            if i % 2 == 0:
                x = residual = x + residual
            x = self.bns[i - 1](x)
        return self.output(x.mean(dim=(2, 3)))


def torch_twin(name: str, variables) -> torch.nn.Module:
    """The PyTorch network with the flax ``variables`` copied in (NHWC → NCHW)."""
    def conv(w):
        return torch.tensor(np.asarray(w)).permute(3, 2, 0, 1).contiguous()

    def linear(w):
        return torch.tensor(np.asarray(w)).T.contiguous()

    p = variables["params"]
    with torch.no_grad():
        if name == "cnn-trad-pool2":
            net = TorchCnnTradPool2(NUM_LABELS)
            for i, c in ((0, net.conv1), (1, net.conv2)):
                c.weight.copy_(conv(p[f"Conv_{i}"]["kernel"]))
                c.bias.copy_(torch.tensor(np.asarray(p[f"Conv_{i}"]["bias"])))
            # flax flattens (time, freq, channel), PyTorch (channel, time, freq).
            w = np.asarray(p["Dense_0"]["kernel"]).reshape(32, 13, 64, NUM_LABELS)
            net.output.weight.copy_(torch.tensor(w.transpose(3, 2, 0, 1).reshape(NUM_LABELS, -1)))
        else:
            net = TorchRes8(NUM_LABELS)
            stats = variables["batch_stats"]
            for i, c in enumerate(net.convs):
                c.weight.copy_(conv(p[f"Conv_{i}"]["kernel"]))
            for i, bn in enumerate(net.bns):
                bn.running_mean.copy_(torch.tensor(np.asarray(stats[f"BatchNorm_{i}"]["mean"])))
                bn.running_var.copy_(torch.tensor(np.asarray(stats[f"BatchNorm_{i}"]["var"])))
            net.output.weight.copy_(linear(p["Dense_0"]["kernel"]))
        net.output.bias.copy_(torch.tensor(np.asarray(p["Dense_0"]["bias"])))
    return net


# --- measurements ----------------------------------------------------------------------


def matmul_rate(device: torch.device, n: int) -> dict:
    """Dense float32 matmul FLOP/s of both frameworks: the practical compute ceiling."""
    a = jax.random.normal(jax.random.key(0), (n, n))
    mm = jax.jit(lambda a: a @ a)
    t_jax = median_time(lambda: mm(a).block_until_ready())
    at = torch.randn(n, n, device=device)
    t_torch = median_time(lambda: _sync(device, at @ at))
    return {"n": n, "jax_flops": 2 * n**3 / t_jax, "torch_flops": 2 * n**3 / t_torch}


def _sync(device, out):
    if device.type == "cuda":
        torch.cuda.synchronize()
    return out


def bench_inference(name, variables, net, front, device, batch, repeat, peak) -> dict:
    module = speech.make_model(name, NUM_LABELS)
    infer = jax.jit(lambda v, w: module.apply(v, jax.vmap(speech.mfcc)(w), train=False))
    waves = 0.1 * np.random.default_rng(batch).standard_normal((batch, 16000)).astype(np.float32)
    w_jax = jnp.asarray(waves)
    w_torch = torch.tensor(waves, device=device)
    with torch.inference_mode():
        out_torch = net(front(w_torch)).cpu().numpy()
    out_jax = np.asarray(infer(variables, w_jax))
    err = float(np.max(np.abs(out_jax - out_torch)) / max(np.max(np.abs(out_jax)), 1e-12))
    # On GPUs both frameworks run float32 convolutions in TF32 (10-bit mantissa) by default.
    if err > (2e-2 if device.type == "cuda" else 1e-3):
        raise AssertionError(f"{name}: JAX and PyTorch disagree (relative error {err:.2e})")
    t_jax = median_time(lambda: infer(variables, w_jax).block_until_ready(), repeat=repeat)

    def torch_call():
        with torch.inference_mode():
            return _sync(device, net(front(w_torch)))

    t_torch = median_time(torch_call, repeat=repeat)
    flops = speech.flops_per_example(name, NUM_LABELS) * batch
    return {"model": name, "batch": batch, "jax_s": t_jax, "torch_s": t_torch,
            "jax_clips_per_s": batch / t_jax, "torch_clips_per_s": batch / t_torch,
            "jax_floor_fraction": flops / t_jax / peak, "torch_floor_fraction":
            flops / t_torch / peak, "max_relative_difference": err}


def bench_training(name, variables, net, front, device, batch, repeat) -> dict:
    """One optimiser step: JAX's real training step (augmentation, MFCC, SGD) vs PyTorch."""
    model = speech.make_model(name, NUM_LABELS)
    rng = np.random.default_rng(0)
    audio = jnp.asarray(rng.integers(-3000, 3000, (512, 16000), dtype=np.int16))
    noise = jnp.asarray(rng.integers(-3000, 3000, (4, 32000), dtype=np.int16))
    tx = _train._optimizer(_train.Optimizer("sgd", 0.1, (), 0.9, 1e-5))
    augmentation = Augmentation(1600, 0.8, 0.1, 0.5, (4800, 9600))
    index = jnp.asarray(rng.integers(0, 512, batch))
    silent = jnp.zeros(batch, bool)
    labels = jnp.asarray(rng.integers(0, NUM_LABELS, batch))
    context = jnp.arange(512)
    # Copies: the step donates its state, and ``variables`` is used again afterwards.
    state = [_train._new_state(model, jax.tree.map(jnp.copy, variables), tx)]

    def jax_step():
        state[0], loss = _train._train_step(state[0], audio, noise, context, index, silent,
                                            labels, jax.random.key(1),
                                            augmentation=augmentation)
        loss.block_until_ready()

    t_jax = median_time(jax_step, repeat=repeat)
    net.train()
    opt = torch.optim.SGD(net.parameters(), lr=0.1, momentum=0.9, weight_decay=1e-5)
    waves = torch.tensor(np.asarray(audio[:batch]) / 32768.0, dtype=torch.float32,
                         device=device)
    target = torch.tensor(np.asarray(labels), dtype=torch.long, device=device)

    def torch_step():
        opt.zero_grad(set_to_none=True)
        loss = torch.nn.functional.cross_entropy(net(front(waves)), target)
        loss.backward()
        opt.step()
        _sync(device, loss)

    t_torch = median_time(torch_step, repeat=repeat)
    net.eval()
    return {"model": name, "batch": batch, "jax_step_s": t_jax, "torch_step_s": t_torch}


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    preset = PRESETS[args.preset]
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    print(f"jax on {jax.devices()[0].device_kind}, torch on {device} "
          f"({torch.get_num_threads()} threads)")
    peak = matmul_rate(device, 4096 if device.type == "cuda" else 2048)
    ceiling = max(peak["jax_flops"], peak["torch_flops"])
    inference, training = [], []
    for name in sorted(speech.MODELS):
        module = speech.make_model(name, NUM_LABELS)
        variables = jax.jit(module.init)(jax.random.key(0), jnp.zeros((1, 101, 40)))
        if "batch_stats" in variables:  # non-trivial statistics, so the check means something
            variables = {**variables, "batch_stats": jax.tree.map(
                lambda s: s + 0.5 * jax.random.uniform(jax.random.key(1), s.shape),
                variables["batch_stats"])}
        net = torch_twin(name, variables).to(device).eval()
        front = TorchMfcc().to(device)
        for batch in preset["batches"]:
            r = bench_inference(name, variables, net, front, device, batch, preset["repeat"],
                                ceiling)
            inference.append(r)
            print(f"infer {name:15s} batch {batch:5d}: jax {r['jax_clips_per_s']:10.0f} "
                  f"clips/s ({100 * r['jax_floor_fraction']:5.1f} % of matmul rate), torch "
                  f"{r['torch_clips_per_s']:10.0f} clips/s "
                  f"({100 * r['torch_floor_fraction']:5.1f} %)")
        for batch in preset["train_batches"]:
            r = bench_training(name, variables, net, front, device, batch, preset["repeat"])
            training.append(r)
            print(f"train {name:15s} batch {batch:5d}: jax {1000 * r['jax_step_s']:8.1f} ms"
                  f"/step, torch {1000 * r['torch_step_s']:8.1f} ms/step")
    write("speech", {"preset": args.preset, "torch_device": str(device),
                     "torch_threads": torch.get_num_threads(), "cpu_count": os.cpu_count(),
                     "matmul": peak, "inference": inference, "training": training,
                     "flops_per_example": {n: speech.flops_per_example(n, NUM_LABELS)
                                           for n in speech.MODELS}}, args.out)


if __name__ == "__main__":
    main()
