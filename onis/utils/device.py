"""The torch device of the stages: params.yaml ``device`` (``auto`` | ``cpu`` | ``cuda``).

``auto`` takes CUDA where torch sees a GPU, else the CPU.  ``onis.cli`` calls :func:`use` once
per command, before any model exists: on CUDA it makes CUDA torch's default device
(``torch.set_default_device``), so modules, ``torch.as_tensor`` of numpy arrays, the
checkpoints (``map_location=current()``) and the generators (:func:`generator`) all live
there; the environments stay on the CPU and hand numpy arrays across (``.cpu().numpy()``).
On the CPU nothing is set (no torch function mode, no overhead) and nothing changes.

``device`` is an execution setting, like ``--threads``: no stage's params hash includes it,
so switching it reruns nothing (results on CUDA differ from the CPU's in the last bits and
in the random streams of CUDA generators; rerun with ``--forceall`` to regenerate).
"""
from __future__ import annotations

import glob
import logging
import os

from onis.constants import DEVICES, PRECISIONS
from onis.utils.errors import BadInput

log = logging.getLogger(__name__)
_current = "cpu"


def _gpu_visible() -> bool:
    """Cheap pre-check, so that a CPU-only stage need not import torch to resolve ``auto``."""
    if os.environ.get("CUDA_VISIBLE_DEVICES", None) in ("", "-1"):
        return False
    return bool(glob.glob("/dev/nvidia[0-9]*")) or os.path.exists("/proc/driver/nvidia/version")


def resolve(spec: str) -> str:
    """``auto`` | ``cpu`` | ``cuda`` -> the device a stage runs on (BadInput if unavailable)."""
    if spec not in DEVICES:
        raise BadInput(f"device: {spec!r} is not one of {', '.join(DEVICES)}")
    if spec == "cpu" or (spec == "auto" and not _gpu_visible()):
        return "cpu"
    # every stage runs deterministic kernels (onis.utils.seeding.setup_torch): cuBLAS's workspace
    # setting must be in the environment before torch touches CUDA
    from onis.utils.seeding import CUBLAS_WORKSPACE

    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", CUBLAS_WORKSPACE)
    import torch

    if torch.cuda.is_available():
        return "cuda"
    if spec == "cuda":
        raise BadInput("device: cuda, but torch sees no CUDA device (torch.cuda.is_available() is False); "
                       "set device: auto or cpu in params.yaml (or --set device=cpu)")
    return "cpu"


def use(spec: str) -> str:
    """Resolve ``spec`` and make it the device of everything that follows in this process."""
    global _current
    dev = resolve(spec)
    if dev != "cpu":
        import torch

        torch.set_default_device(dev)
        log.info("device: %s (%s)", dev, torch.cuda.get_device_name(0))
    _current = dev
    return dev


def current() -> str:
    return _current


def bf16_native(device: str) -> bool:
    """Whether ``device`` computes bfloat16 natively: a CUDA GPU with bf16 support, or a CPU with
    AVX-512 BF16 or AMX.  Elsewhere torch emulates bf16 and autocast is slower than float32 (a
    DT-sized training step on an AVX2-only CPU: ~10x, docs/benchmarks.md)."""
    import torch

    if device == "cuda":
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported())
    probes = (getattr(torch.cpu, "_is_avx512_bf16_supported", None), getattr(torch.cpu, "_is_amx_tile_supported", None))
    return any(bool(f()) for f in probes if f is not None)


def precision(spec: str, device: str) -> str:
    """A forward pass's precision ``auto`` | ``fp32`` | ``bf16`` -> ``fp32`` | ``bf16`` on ``device``:
    ``auto`` takes bf16 where the device computes it natively (:func:`bf16_native`), else fp32."""
    if spec not in PRECISIONS:
        raise ValueError(f"precision {spec!r} (allowed: {', '.join(PRECISIONS)})")
    if spec == "auto":
        return "bf16" if bf16_native(device) else "fp32"
    return spec


def generator(seed: int):
    """A seeded torch generator on the current device."""
    import torch

    return torch.Generator(device=_current).manual_seed(int(seed))
