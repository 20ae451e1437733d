"""params.yaml ``device``: auto | cpu | cuda for every torch stage
(onis.utils.device).  The CUDA run itself is ``tools/gpu_smoke.sh`` (the last test here runs it
where torch sees a GPU and skips elsewhere, saying so)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import ROOT, sm_env, tool
from onis.utils import device
from onis.utils.errors import BadInput


def test_auto_is_the_cpu_without_a_gpu(monkeypatch):
    monkeypatch.setattr(device, "_gpu_visible", lambda: False)
    assert device.resolve("auto") == "cpu" and device.resolve("cpu") == "cpu"


def test_cuda_without_a_gpu_is_refused_with_the_key(monkeypatch):
    import torch

    monkeypatch.setattr(device, "_gpu_visible", lambda: True)      # a driver node, but torch sees no device
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert device.resolve("auto") == "cpu"
    with pytest.raises(BadInput, match="device: cuda.*auto or cpu"):
        device.resolve("cuda")
    with pytest.raises(BadInput, match="not one of auto, cpu, cuda"):
        device.resolve("tpu")


_CUBLAS_PROBE = r"""
import os, sys
os.environ.pop("CUBLAS_WORKSPACE_CONFIG", None)
if sys.argv[1] == "user":
    os.environ["CUBLAS_WORKSPACE_CONFIG"] = ":16:8"
import torch
from onis.utils import device
seen = []
device._gpu_visible = lambda: True                       # a GPU node, as resolve sees it ...
torch.cuda.is_available = lambda: seen.append(os.environ.get("CUBLAS_WORKSPACE_CONFIG")) or False
device.resolve("auto")                                    # ... torch's first CUDA question
from onis.utils.seeding import setup_torch
os.environ.pop("CUBLAS_WORKSPACE_CONFIG", None) if sys.argv[1] == "stage" else None
setup_torch(1, 0)                                         # a stage's start: deterministic kernels
print(seen[0], os.environ.get("CUBLAS_WORKSPACE_CONFIG"), torch.cuda.is_initialized())
"""


@pytest.mark.parametrize("case,expect", [("device", ":4096:8 :4096:8 False"), ("stage", ":4096:8 :4096:8 False"),
                                         ("user", ":16:8 :16:8 False")])
def test_cublas_workspace_is_set_before_torch_touches_cuda(case, expect):
    """Deterministic kernels on CUDA need CUBLAS_WORKSPACE_CONFIG before the first cuBLAS call:
    the device check sets it before torch's first CUDA question, a stage's setup_torch sets it
    before any kernel, and a value the user set is kept (runs on the CPU)."""
    env = {k: v for k, v in os.environ.items() if k != "CUBLAS_WORKSPACE_CONFIG"}
    out = subprocess.run([sys.executable, "-c", _CUBLAS_PROBE, case], env=env, capture_output=True, text=True,
                         cwd=ROOT, check=True).stdout.split()
    assert " ".join(out) == expect


def test_cpu_sets_no_default_device():
    import torch

    assert device.use("cpu") == "cpu" and device.current() == "cpu"
    assert torch.zeros(1).device.type == "cpu"
    g = device.generator(3)
    assert g.device.type == "cpu" and torch.rand(2, generator=g).tolist() == \
        torch.rand(2, generator=torch.Generator().manual_seed(3)).tolist()


def test_device_is_validated_and_in_no_stage_hash():
    from onis.config import ConfigError, load_config
    from onis.pipeline import Pipeline

    with pytest.raises(ConfigError, match="device.*'tpu'.*auto"):
        load_config(ROOT / "params.yaml", "tiny", overrides={"device": "tpu"})
    pipe = Pipeline.from_params(str(ROOT / "params.yaml"), profile="tiny")
    assert not any(k == "device" or k.startswith("device.") for st in pipe.stages for k in st.params)


@pytest.mark.skipif(os.path.exists("/dev/nvidia0"), reason="a GPU is here: the refusal needs a machine without one")
def test_a_torch_stage_asked_for_cuda_on_a_cpu_machine_exits_2(tmp_path):
    p = subprocess.run([tool("onis"), "train-s-onis", "--params", str(ROOT / "params.yaml"), "--profile", "tiny",
                        "--set", "device=cuda", "--index", str(tmp_path / "index.json"), "--backbone",
                        str(tmp_path / "backbone.json"), "--emb", str(tmp_path / "emb.h5"), "--out",
                        str(tmp_path / "s_onis.pt")], cwd=tmp_path, env=sm_env(tmp_path, PYTHONPATH=ROOT),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr[-2000:]
    assert "device: cuda" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "s_onis.pt").exists()


@pytest.mark.slow
def test_gpu_smoke():
    import torch

    if not torch.cuda.is_available():
        pytest.skip("no CUDA device here (torch.cuda.is_available() is False): tools/gpu_smoke.sh needs a GPU")
    p = subprocess.run(["bash", str(ROOT / "tools/gpu_smoke.sh")], cwd=ROOT, capture_output=True, text=True,
                       timeout=3600)
    assert p.returncode == 0, (p.stdout + p.stderr)[-4000:]
