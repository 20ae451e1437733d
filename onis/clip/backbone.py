"""CLIP backbones (open_clip): ``openai`` ViT-B-32, the in-pipeline ``domain`` model, ``random``.

``load_backbone(spec) -> Backbone``.  ``spec`` is a dict ``{"name": ..., "path": ...}``, a
backbone name, or the path of ``results/clip/backbone.json`` (the record that stage
``resolve_backbone`` writes; its ``weights_sha256`` is checked on load)::

    bb = load_backbone("results/clip/backbone.json")
    z = bb.encode_images(frames_uint8_NHWC)          # np.float32 (N, D), L2-normalised
    t = bb.encode_text(["slide puck", "open door"])  # torch (N, D), normalised, no grad

Backbones
* ``openai``: ViT-B-32 with OpenAI's CLIP weights (the paper's; QuickGELU).  Weights come
  from, in order: ``spec["path"]`` (params key ``clip.openai_path``: a checkpoint file --
  open_clip ``.safetensors`` / ``.bin``, or OpenAI's JIT ``ViT-B-32.pt`` -- or a folder
  holding one, e.g. a Hugging Face snapshot), the Hugging Face cache
  (``timm/vit_base_patch32_clip_224.openai``), OpenAI's legacy cache ``~/.cache/clip/ViT-B-32.pt``,
  and, when online and ``HF_HUB_OFFLINE`` is not set, a download from the Hub.  Offline
  without weights, :class:`WeightsUnavailable` is raised at once (no retry loop), saying
  how to get them.
* ``domain``: a small open_clip model pretrained inside the pipeline (``onis.clip.domain``,
  stage ``train_domain_clip``) on a separate corpus of single-subtask clips; checkpoint
  ``results/clip/domain.pt`` (model config + state dict).
* ``random``: a tiny random model (tests only).
* ``auto`` (params default): resolved by :func:`resolve_backbone`: ``openai`` when its
  weights can be had, else ``domain``.

Image preprocessing (:meth:`Backbone.preprocess`): uint8 NHWC -> float, bicubic antialiased
resize to the model's input size (frames are square, so no crop), open_clip's mean/std
normalisation -- the same function in training (domain) and inference.  On CPU the image
tower runs in bfloat16 where it pays (``precision: auto`` = bf16 for ``openai`` on a CPU that computes
bf16 natively, AVX-512 BF16 or AMX: ~5x faster than fp32 on 2 such cores, ``benchmarks/bench_clip.py``;
elsewhere fp32, torch's bf16 emulation being slower); the text tower always runs in fp32.
"""
from __future__ import annotations

import copy
import hashlib
import json
import logging
import os
import socket
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from onis.constants import PRECISIONS
from onis.utils.device import precision as resolve_precision

log = logging.getLogger(__name__)

NAMES = ("openai", "domain", "random")
CHOICES = ("auto",) + NAMES
OPENAI_MODEL = "ViT-B-32"
OPENAI_HF_HUB = "timm/vit_base_patch32_clip_224.openai"
HF_WEIGHT_FILES = ("open_clip_model.safetensors", "open_clip_pytorch_model.bin")
LEGACY_OPENAI_CACHE = Path("~/.cache/clip/ViT-B-32.pt")
RANDOM_CFG = {
    "embed_dim": 32,
    "vision_cfg": {"image_size": 32, "layers": 2, "width": 64, "patch_size": 8, "head_width": 32},
    "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2},
}


class WeightsUnavailable(RuntimeError):
    """The ``openai`` weights are neither local, cached, nor downloadable (offline)."""


def how_to_get_openai_weights(hf_hub: str = OPENAI_HF_HUB) -> str:
    return (
        f"To use the `openai` CLIP backbone (ViT-B-32, the paper's), get its weights: online, run "
        f"`huggingface-cli download {hf_hub}` (or `hf download {hf_hub}`) to fill the Hugging Face cache, "
        f"or put a checkpoint file or folder on this machine and set `clip.openai_path: /path/to/it` in "
        f"params.yaml (open_clip `open_clip_model.safetensors` / `open_clip_pytorch_model.bin`, or OpenAI's "
        f"`ViT-B-32.pt`).  Alternative without the weights: `clip.backbone: domain` (or `auto`), a small CLIP "
        f"pretrained inside the pipeline (stage train_domain_clip; docs/method.md, section 5).")


# --------------------------------------------------------------------------- helpers
from onis.utils.io import file_sha256 as sha256_file  # noqa: E402  (one helper, re-exported)


def sha256_state_dict(sd: Mapping[str, Any]) -> str:
    h = hashlib.sha256()
    for k in sorted(sd):
        v = sd[k]
        h.update(k.encode())
        if hasattr(v, "detach"):
            h.update(v.detach().cpu().contiguous().float().numpy().tobytes())
    return h.hexdigest()


def hf_offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "").strip().lower() in ("1", "true", "yes", "on")


def _online(host: str = "huggingface.co", timeout: float = 2.0) -> bool:
    try:
        with socket.create_connection((host, 443), timeout=timeout):
            return True
    except OSError:
        return False


_CONFIG_DIR: Path | None = None


def register_model_config(name: str, cfg: Mapping[str, Any]) -> str:
    """Register an open_clip model config under ``name`` (``open_clip.add_model_config``)."""
    global _CONFIG_DIR
    import open_clip

    if _CONFIG_DIR is None:
        import atexit
        import shutil

        _CONFIG_DIR = Path(tempfile.mkdtemp(prefix="onis-open-clip-configs-"))
        # open_clip reads the configs into memory when they are added: the folder may go at exit
        atexit.register(shutil.rmtree, _CONFIG_DIR, True)
        open_clip.add_model_config(_CONFIG_DIR)
    (_CONFIG_DIR / f"{name}.json").write_text(json.dumps(cfg, sort_keys=True))
    open_clip.add_model_config(_CONFIG_DIR)  # rescans the registry
    return name


def config_name(prefix: str, cfg: Mapping[str, Any]) -> str:
    return f"{prefix}-{hashlib.sha256(json.dumps(cfg, sort_keys=True).encode()).hexdigest()[:10]}"


def _create(model_name: str, quick_gelu: bool = False):
    import open_clip

    logging.disable(logging.WARNING)  # open_clip logs to the root logger ("No pretrained weights loaded")
    try:
        model = open_clip.create_model(model_name, pretrained=None, force_quick_gelu=quick_gelu,
                                       pretrained_text=False, pretrained_image=False)
        tokenizer = open_clip.get_tokenizer(model_name)
    finally:
        logging.disable(logging.NOTSET)
    model.eval()
    return model, tokenizer


def text_features(model, tokens, truncate: bool = True, normalize: bool = True):
    """open_clip's ``encode_text`` (token + positional embedding, causal transformer, ln_final,
    EOT (argmax) pooling, projection), on ``tokens[:, :L]`` with L the longest sequence when
    ``truncate`` (exact: the causal mask means padding never reaches the EOT token)."""
    if truncate:
        L = int(tokens.argmax(dim=-1).max().item()) + 1
        tokens = tokens[:, :L]
    x = model.token_embedding(tokens)
    return run_text_tower(model, x, tokens.argmax(dim=-1), normalize=normalize)


def run_text_tower(model, x, eot_index, normalize: bool = True):
    """The text tower after the token embedding: x (N, L, width) -> (N, D)."""
    import torch
    import torch.nn.functional as F

    L = x.shape[1]
    cast = model.transformer.get_cast_dtype()
    x = x.to(cast) + model.positional_embedding[:L].to(cast)
    mask = model.attn_mask
    if mask is not None:
        mask = mask[:L, :L]
    x = model.transformer(x, attn_mask=mask)
    x = model.ln_final(x)
    x = x[torch.arange(x.shape[0], device=x.device), eot_index]
    proj = model.text_projection
    if proj is not None:
        x = proj(x) if isinstance(proj, torch.nn.Linear) else x @ proj
    return F.normalize(x, dim=-1) if normalize else x


# --------------------------------------------------------------------------- Backbone
@dataclass
class Backbone:
    name: str                       # openai | domain | random
    model: Any                      # the open_clip model (fp32, eval mode)
    tokenizer: Callable
    model_name: str                 # open_clip config name
    weights_sha256: str
    weights_path: str | None = None
    resolved_from: str = ""
    precision: str = "auto"         # image tower: auto | fp32 | bf16
    device: str = "cpu"
    _visual_lp: Any = field(default=None, repr=False)

    # -- shape facts
    @property
    def embed_dim(self) -> int:
        return int(self.model.text_projection.shape[1])

    @property
    def image_size(self) -> int:
        s = self.model.visual.image_size
        return int(s[0] if isinstance(s, (tuple, list)) else s)

    @property
    def text_width(self) -> int:
        return int(self.model.token_embedding.embedding_dim)

    @property
    def context_length(self) -> int:
        return int(self.model.positional_embedding.shape[0])

    @property
    def mean_std(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        cfg = getattr(self.model.visual, "preprocess_cfg", None) or {}
        from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD

        return tuple(cfg.get("mean", OPENAI_DATASET_MEAN)), tuple(cfg.get("std", OPENAI_DATASET_STD))

    def image_dtype(self):
        import torch

        p = self.precision
        if p == "auto":   # the openai ViT in bf16 where the CPU computes it natively; the small domain CLIP in fp32
            p = resolve_precision(p, self.device) if (self.name == "openai" and self.device == "cpu") else "fp32"
        return torch.bfloat16 if p == "bf16" else torch.float32

    def describe(self) -> dict:
        return {"name": self.name, "model_name": self.model_name, "weights_path": self.weights_path,
                "weights_sha256": self.weights_sha256, "embed_dim": self.embed_dim,
                "image_size": self.image_size, "text_width": self.text_width,
                "resolved_from": self.resolved_from}

    def label(self) -> str:
        """Short human label, e.g. for tables.md: ``openai (ViT-B-32, sha 1a2b3c4d)``."""
        return f"{self.name} ({self.model_name}, weights sha256 {self.weights_sha256[:12]})"

    # -- images
    def preprocess(self, frames, dtype=None):
        """uint8 (N, H, W, 3) numpy/torch -> normalised float (N, 3, S, S) on the device."""
        return preprocess_frames(frames, self.image_size, *self.mean_std, device=self.device, dtype=dtype)

    def _visual(self):
        import torch

        dt = self.image_dtype()
        if dt == torch.float32:
            return self.model.visual
        if self._visual_lp is None:
            self._visual_lp = copy.deepcopy(self.model.visual).to(dt).eval()
        return self._visual_lp

    def encode_images(self, frames_uint8_NHWC: np.ndarray, batch: int = 256, progress: bool = False) -> np.ndarray:
        """L2-normalised image embeddings, float32 (N, D)."""
        import torch
        import torch.nn.functional as F

        frames = np.asarray(frames_uint8_NHWC)
        if frames.ndim == 3:
            frames = frames[None]
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ValueError(f"encode_images: expected uint8 (N, H, W, 3), got {frames.dtype} {frames.shape}")
        out = np.empty((len(frames), self.embed_dim), np.float32)
        vis, dt = self._visual(), self.image_dtype()
        with torch.inference_mode():
            for i in range(0, len(frames), batch):
                x = self.preprocess(frames[i:i + batch], dtype=dt)
                z = vis(x).float()
                out[i:i + len(x)] = F.normalize(z, dim=-1).cpu().numpy()
        return out

    # -- text
    def tokenize(self, texts: Sequence[str]):
        return self.tokenizer(list(texts)).to(self.device)

    def encode_text(self, texts: Sequence[str]):
        """Normalised text embeddings, torch float32 (N, D), no grad."""
        import torch

        if isinstance(texts, str):
            texts = [texts]
        with torch.no_grad():
            return text_features(self.model, self.tokenize(texts)).float()


def preprocess_frames(frames, size: int, mean, std, device: str = "cpu", dtype=None):
    import torch
    import torch.nn.functional as F

    x = frames if isinstance(frames, torch.Tensor) else torch.as_tensor(np.ascontiguousarray(frames))
    x = x.to(device).permute(0, 3, 1, 2).float().div_(255.0)
    if x.shape[-1] != size or x.shape[-2] != size:
        x = F.interpolate(x, size=(size, size), mode="bicubic", antialias=True, align_corners=False).clamp_(0, 1)
    m = torch.tensor(mean, device=x.device).view(1, 3, 1, 1)
    s = torch.tensor(std, device=x.device).view(1, 3, 1, 1)
    x = (x - m) / s
    return x.to(dtype) if dtype is not None else x


# --------------------------------------------------------------------------- openai weights
def _find_in_dir(d: Path) -> Path | None:
    for name in HF_WEIGHT_FILES + ("ViT-B-32.pt",):
        if (d / name).is_file():
            return d / name
    for pat in ("*.safetensors", "*.bin", "*.pt", "*.pth"):
        hits = sorted(d.rglob(pat))
        if hits:
            return hits[0]
    return None


def find_openai_weights(path: str | None = None, hf_hub: str = OPENAI_HF_HUB,
                        allow_download: bool = True) -> tuple[str, str]:
    """``(weights_file, how)`` with how in local_path | hf_cache | legacy_cache | download.

    Raises :class:`WeightsUnavailable` at once when offline (``HF_HUB_OFFLINE`` set, or
    huggingface.co unreachable in 2 s) and no local or cached weights exist."""
    if path:
        p = Path(path).expanduser()
        if p.is_file():
            return str(p), "local_path"
        if p.is_dir():
            f = _find_in_dir(p)
            if f is not None:
                return str(f), "local_path"
        raise WeightsUnavailable(f"clip.openai_path = {path!r}: no checkpoint file there. "
                                 + how_to_get_openai_weights(hf_hub))
    try:
        from huggingface_hub import try_to_load_from_cache

        for fname in HF_WEIGHT_FILES:
            hit = try_to_load_from_cache(repo_id=hf_hub, filename=fname)
            if isinstance(hit, str) and os.path.isfile(hit):
                return hit, "hf_cache"
    except ImportError:  # pragma: no cover
        pass
    legacy = LEGACY_OPENAI_CACHE.expanduser()
    if legacy.is_file():
        return str(legacy), "legacy_cache"
    if not allow_download:
        raise WeightsUnavailable("the openai CLIP weights are not on this machine (download not allowed). "
                                 + how_to_get_openai_weights(hf_hub))
    if hf_offline():
        raise WeightsUnavailable("the openai CLIP weights are not on this machine and HF_HUB_OFFLINE is set. "
                                 + how_to_get_openai_weights(hf_hub))
    if not _online():
        raise WeightsUnavailable("the openai CLIP weights are not on this machine and huggingface.co cannot be "
                                 "reached (offline). " + how_to_get_openai_weights(hf_hub))
    from huggingface_hub import hf_hub_download

    errors = []
    for fname in HF_WEIGHT_FILES:
        try:
            return hf_hub_download(repo_id=hf_hub, filename=fname), "download"
        except Exception as e:  # noqa: BLE001
            errors.append(f"{fname}: {type(e).__name__}: {e}")
    raise WeightsUnavailable(f"download of {hf_hub} failed ({'; '.join(errors)}). " + how_to_get_openai_weights(hf_hub))


def _load_weights_into(model, path: str) -> None:
    import open_clip
    import torch

    try:
        open_clip.load_checkpoint(model, path, strict=True)
        return
    except RuntimeError as e:
        if "size mismatch" in str(e) or "Missing key" in str(e) or "Unexpected key" in str(e):
            raise
        err = e
    except Exception as e:  # noqa: BLE001 - e.g. a TorchScript archive under weights_only
        err = e
    try:  # OpenAI's original TorchScript ViT-B-32.pt
        sd = torch.jit.load(path, map_location="cpu").state_dict()
    except Exception:  # noqa: BLE001
        raise RuntimeError(f"cannot load CLIP weights from {path}: {err}") from err
    for k in ("input_resolution", "context_length", "vocab_size"):
        sd.pop(k, None)
    model.load_state_dict(sd, strict=True)


def load_openai(path: str | None = None, model_name: str = OPENAI_MODEL, hf_hub: str = OPENAI_HF_HUB,
                quick_gelu: bool = True, allow_download: bool = True, expected_sha256: str | None = None,
                precision: str = "auto", device: str = "cpu") -> Backbone:
    wpath, how = find_openai_weights(path, hf_hub, allow_download)
    sha = sha256_file(wpath)
    if expected_sha256 and sha != expected_sha256:
        raise RuntimeError(f"openai CLIP weights {wpath}: sha256 {sha[:16]}... differs from the recorded "
                           f"{expected_sha256[:16]}... (rerun stage resolve_backbone)")
    model, tok = _create(model_name, quick_gelu=quick_gelu)
    _load_weights_into(model, wpath)
    log.info("clip: openai backbone %s from %s (%s), sha256 %s", model_name, wpath, how, sha[:12])
    return Backbone("openai", model.to(device).eval(), tok, model_name, sha, wpath, how, precision, device)


# --------------------------------------------------------------------------- domain / random
def load_domain(path: str, expected_sha256: str | None = None, precision: str = "auto",
                device: str = "cpu") -> Backbone:
    import torch

    if not os.path.isfile(path):
        raise FileNotFoundError(f"domain CLIP checkpoint {path} does not exist: run stage train_domain_clip "
                                f"(`onis train-domain-clip ...`, or `snakemake -j2 all`)")
    sha = sha256_file(path)
    if expected_sha256 and sha != expected_sha256:
        raise RuntimeError(f"domain CLIP checkpoint {path}: sha256 {sha[:16]}... differs from the recorded "
                           f"{expected_sha256[:16]}... (rerun stage resolve_backbone)")
    ckpt = torch.load(path, map_location="cpu", weights_only=True)
    cfg = ckpt["model_cfg"]
    name = register_model_config(ckpt.get("model_name") or config_name("onis-domain", cfg), cfg)
    model, tok = _create(name)
    model.load_state_dict(ckpt["state_dict"], strict=True)
    return Backbone("domain", model.to(device).eval(), tok, name, sha, str(path), "domain_checkpoint",
                    precision, device)


def build_model(cfg: Mapping[str, Any], prefix: str, seed: int | None = None):
    """A freshly initialised open_clip model for config ``cfg`` (registered as ``prefix-<hash>``)."""
    import torch

    from onis.utils.device import current

    name = register_model_config(config_name(prefix, cfg), cfg)
    with torch.device("cpu"), torch.random.fork_rng(devices=[]):   # the same initial weights on every device
        if seed is not None:
            torch.manual_seed(seed)
        model, tok = _create(name)
    return model.to(current()), tok, name


def load_random(seed: int = 0, cfg: Mapping[str, Any] | None = None, precision: str = "fp32",
                device: str = "cpu") -> Backbone:
    model, tok, name = build_model(cfg or RANDOM_CFG, "onis-random", seed)
    sha = sha256_state_dict(model.state_dict())
    return Backbone("random", model.to(device).eval(), tok, name, sha, None, f"random(seed={seed})", precision, device)


# --------------------------------------------------------------------------- entry point
def _read_spec(spec: Any) -> dict:
    if isinstance(spec, Backbone):
        raise TypeError("load_backbone: already a Backbone")
    if isinstance(spec, (str, os.PathLike)):
        s = os.fspath(spec)
        if s in CHOICES:
            return {"name": s}
        if s.endswith(".json") or os.path.isfile(s):
            with open(s) as f:
                rec = json.load(f)
            rec["_record"] = s
            return rec
        raise FileNotFoundError(f"load_backbone: {s!r} is neither a backbone name {list(CHOICES)} nor a "
                                f"backbone record (results/clip/backbone.json: run stage resolve_backbone)")
    if isinstance(spec, Mapping):
        return dict(spec)
    raise TypeError(f"load_backbone: spec must be a dict, a name or a path, got {type(spec).__name__}")


def load_backbone(spec: Any, device: str | None = None, precision: str | None = None) -> Backbone:
    """Load a backbone from a spec dict, a name, or a ``backbone.json`` record (see module doc).

    Spec keys: ``name`` (openai | domain | random | auto), ``path`` / ``weights_path`` (openai:
    checkpoint file or folder; domain: ``domain.pt``), ``weights_sha256`` (checked when
    given), ``model`` (open_clip config for openai; default ViT-B-32), ``hf_hub``,
    ``quick_gelu`` (openai: default True), ``seed`` (random), ``precision``, ``device``,
    ``domain_path`` (auto: the domain fallback), ``allow_download`` (default True).
    """
    s = _read_spec(spec)
    name = s.get("name")
    if name not in CHOICES:
        raise ValueError(f"load_backbone: name = {name!r}: must be one of {list(CHOICES)}")
    if not device:
        from onis.utils.device import current

        device = s.get("device") or current()
    precision = precision or s.get("precision") or "auto"
    if precision not in PRECISIONS:
        raise ValueError(f"load_backbone: precision = {precision!r}: must be one of {list(PRECISIONS)}")
    path = s.get("path") or s.get("weights_path")
    sha = s.get("weights_sha256")
    if name == "auto":
        rec = resolve_backbone("auto", openai_path=path, domain_path=s.get("domain_path"),
                               hf_hub=s.get("hf_hub", OPENAI_HF_HUB), model_name=s.get("model", OPENAI_MODEL))
        return load_backbone(rec, device=device, precision=precision)
    if name == "openai":
        bb = load_openai(path, s.get("model") or s.get("model_name") or OPENAI_MODEL,
                         s.get("hf_hub", OPENAI_HF_HUB), bool(s.get("quick_gelu", True)),
                         bool(s.get("allow_download", True)), sha, precision, device)
    elif name == "domain":
        if not path:
            raise ValueError("load_backbone: the domain backbone needs `path` (results/clip/domain.pt)")
        bb = load_domain(path, sha, precision, device)
    else:
        bb = load_random(int(s.get("seed", 0)), s.get("model_cfg"), precision if precision != "auto" else "fp32",
                         device)
        if sha and sha != bb.weights_sha256:
            raise RuntimeError("random backbone: sha256 differs from the record")
    if s.get("resolved_from"):
        bb.resolved_from = s["resolved_from"]
    return bb


def resolve_backbone(choice: str, openai_path: str | None = None, domain_path: str | None = None,
                     hf_hub: str = OPENAI_HF_HUB, model_name: str = OPENAI_MODEL,
                     allow_download: bool = True) -> dict:
    """Decide which backbone ``choice`` means on this machine; the record ``backbone.json`` holds.

    ``auto``: ``openai`` when its weights are local, cached, or (online, ``HF_HUB_OFFLINE``
    unset) downloadable; else ``domain``.  ``openai`` fails at once when the weights cannot be
    had.  The record is ``{name, resolved_from, weights_path, weights_sha256, embed_dim,
    image_size, model_name, ...}``: load it with ``load_backbone(path)``."""
    if choice not in CHOICES:
        raise ValueError(f"clip.backbone = {choice!r}: must be one of {list(CHOICES)}")
    why = choice
    if choice in ("auto", "openai"):
        try:
            wpath, how = find_openai_weights(openai_path, hf_hub, allow_download)
            bb = load_openai(wpath, model_name, hf_hub)
            bb.resolved_from = f"{choice}: openai weights from {how}"
        except WeightsUnavailable as e:
            if choice == "openai":
                raise
            log.warning("clip: backbone auto -> domain: %s", str(e).split(". ")[0])
            why = "auto: openai weights unavailable (" + str(e).split(". ")[0] + ")"
            choice = "domain"
    if choice == "domain":
        if not domain_path:
            raise ValueError("resolve_backbone: the domain backbone needs its checkpoint (results/clip/domain.pt)")
        bb = load_domain(domain_path)
        bb.resolved_from = why if why.startswith("auto") else "domain (chosen in params)"
    elif choice == "random":
        bb = load_random(0)
        bb.resolved_from = "random (tests only)"
    return bb.describe()


def backbone_name(bb) -> str:
    """``bb.label()`` (e.g. ``openai (ViT-B-32, weights sha256 ...)``), else its name."""
    lab = getattr(bb, "label", None)
    if callable(lab):
        return str(lab())
    return str(getattr(bb, "name", type(bb).__name__))


def record_label(record: str | os.PathLike | Mapping[str, Any]) -> str:
    """The backbone field of tables.md, from a ``backbone.json`` record (path or dict)."""
    if not isinstance(record, Mapping):
        with open(record) as f:
            record = json.load(f)
    name = record.get("name", "?")
    what = {"openai": "the paper's CLIP: OpenAI weights",
            "domain": "in-pipeline pretrained on its own corpus, NOT the paper's OpenAI CLIP",
            "random": "random weights, tests only"}.get(name, "")
    sha = str(record.get("weights_sha256", ""))[:12]
    return (f"`{name}` ({record.get('model_name', '?')}; {what}; {record.get('resolved_from', '')}; "
            f"weights sha256 `{sha}`)")
