"""Typed, validated parameters: ``params.yaml`` + a profile override.

``load_config(path, profile)`` reads the YAML file, checks the profile overrides
against the schema (a profile may only override keys that exist), merges the chosen
profile over the base sections (dicts merge key by key; lists and scalars replace)
and validates the result.  Any problem raises :class:`ConfigError` at once, naming the
dotted key, e.g.::

    params.yaml: data.render_size = 50: must be one of [64, 96, 112, 128, 224]
    params.yaml: unknown key 'data.foo' (allowed: annotated_episodes, config_ids, ...)

The profile is, in order of precedence, the ``profile`` argument (CLI ``--profile``),
the environment variable ``ONIS_PROFILE`` and the file's top-level ``profile`` key.

The schema is hand-written below (``SCHEMA``); later pipeline stages add their
sections there (and their values to params.yaml).  Values are plain Python types; the
resolved config is exposed as a :class:`Config` (attribute and item access, dotted
``get``) with a stable ``hash`` (sha256 of the canonical JSON of the resolved values).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import yaml

from onis.constants import CAMERAS, LEVELS, PAIR_STRATEGIES, SUBTASKS

PROFILE_ENV = "ONIS_PROFILE"
REQUIRED_PROFILES = ("tiny", "quick", "paper")
RENDER_SIZES = (64, 96, 112, 128, 224)
ACTIVATIONS = ("leaky_relu", "relu", "gelu", "tanh")
SUBTASK_NAMES = tuple(sorted(SUBTASKS))


class ConfigError(ValueError):
    """Invalid parameters; the message names the dotted key."""


# --------------------------------------------------------------------------- schema
class Spec:
    """A node of the schema: ``check(value, key) -> value`` raises ConfigError."""

    def check(self, value: Any, key: str) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:  # pragma: no cover - abstract
        raise NotImplementedError


def _fail(key: str, value: Any, why: str) -> None:
    raise ConfigError(f"{key} = {value!r}: {why}")


@dataclass
class Int(Spec):
    min: int | None = None
    max: int | None = None
    choices: tuple[int, ...] | None = None

    def check(self, value, key):
        if isinstance(value, bool) or not isinstance(value, int):
            _fail(key, value, f"must be an integer ({self.describe()})")
        if self.choices is not None and value not in self.choices:
            _fail(key, value, f"must be one of {list(self.choices)}")
        _check_range(key, value, self.min, self.max)
        return value

    def describe(self):
        if self.choices is not None:
            return f"one of {list(self.choices)}"
        return "int" + _range_text(self.min, self.max)


@dataclass
class Float(Spec):
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False

    def check(self, value, key):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            _fail(key, value, f"must be a number ({self.describe()})")
        value = float(value)
        if not math.isfinite(value):
            _fail(key, value, "must be finite")
        if self.min_exclusive and self.min is not None and value <= self.min:
            _fail(key, value, f"must be in ({self.min}, {self.max if self.max is not None else 'inf'}]")
        _check_range(key, value, self.min, self.max)
        return value

    def describe(self):
        return "number" + _range_text(self.min, self.max)


@dataclass
class Str(Spec):
    choices: tuple[str, ...] | None = None

    def check(self, value, key):
        if not isinstance(value, str):
            _fail(key, value, f"must be a string ({self.describe()})")
        if self.choices is not None and value not in self.choices:
            _fail(key, value, f"must be one of {list(self.choices)}")
        if not value:
            _fail(key, value, "must not be empty")
        return value

    def describe(self):
        return f"one of {list(self.choices)}" if self.choices else "string"


@dataclass
class Bool(Spec):
    def check(self, value, key):
        if not isinstance(value, bool):
            _fail(key, value, "must be true or false")
        return value

    def describe(self):
        return "true | false"


@dataclass
class List(Spec):
    item: Spec
    min_len: int = 0
    max_len: int | None = None
    length: int | None = None
    unique: bool = False

    def check(self, value, key):
        if not isinstance(value, list):
            _fail(key, value, f"must be a list of {self.item.describe()}")
        if self.length is not None and len(value) != self.length:
            _fail(key, value, f"must have exactly {self.length} items")
        if len(value) < self.min_len:
            _fail(key, value, f"must have at least {self.min_len} items")
        if self.max_len is not None and len(value) > self.max_len:
            _fail(key, value, f"must have at most {self.max_len} items")
        out = [self.item.check(v, f"{key}[{i}]") for i, v in enumerate(value)]
        if self.unique and len(set(map(json.dumps, out))) != len(out):
            _fail(key, value, "items must be unique")
        return out

    def describe(self):
        return f"list of {self.item.describe()}"


@dataclass
class Opt(Spec):
    """An optional key of a Section: may be absent (then it is absent in the config)."""

    spec: Spec

    def check(self, value, key):
        return self.spec.check(value, key)

    def describe(self):
        return f"optional {self.spec.describe()}"


@dataclass
class Section(Spec):
    fields: dict[str, Spec]
    validator: Callable[[dict, str], None] | None = None

    def check(self, value, key):
        if not isinstance(value, Mapping):
            _fail(key, value, f"must be a mapping with keys {sorted(self.fields)}")
        _unknown_keys(value, self.fields, key)
        required = [k for k, s in self.fields.items() if not isinstance(s, Opt)]
        missing = [k for k in required if k not in value]
        if missing:
            raise ConfigError(f"missing key '{_join(key, missing[0])}' (required: {', '.join(sorted(required))})")
        out = {k: self.fields[k].check(value[k], _join(key, k)) for k in self.fields if k in value}
        if self.validator is not None:
            self.validator(out, key)
        return out

    def check_partial(self, value, key):
        """Check an override: only known keys, each of the right type."""
        if not isinstance(value, Mapping):
            _fail(key, value, f"must be a mapping with keys {sorted(self.fields)}")
        _unknown_keys(value, self.fields, key)
        for k, v in value.items():
            spec = self.fields[k]
            spec = spec.spec if isinstance(spec, Opt) else spec
            if isinstance(spec, Section):
                spec.check_partial(v, _join(key, k))
            else:
                spec.check(v, _join(key, k))

    def describe(self):
        return "mapping"


def _join(key: str, sub: str) -> str:
    return f"{key}.{sub}" if key else sub


def _unknown_keys(value: Mapping, fields: Mapping, key: str) -> None:
    for k in value:
        if k not in fields:
            raise ConfigError(f"unknown key '{_join(key, str(k))}' (allowed: {', '.join(sorted(fields))})")


def _check_range(key, value, lo, hi):
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        _fail(key, value, f"must be in [{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]")


def _range_text(lo, hi):
    if lo is None and hi is None:
        return ""
    return f" in [{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"


def _interval(lo: float, hi: float) -> List:
    return List(Float(lo, hi), length=2)


def _ordered_interval(value: list, key: str) -> None:
    if value[0] > value[1]:
        _fail(key, value, "must be [low, high] with low <= high")


# --- cross-field validators
def _check_dynamics(sec: dict, key: str) -> None:
    for name, iv in sec["levels"].items():
        _ordered_interval(iv, _join(key, f"levels.{name}"))
    _ordered_interval(sec["eval_m"], _join(key, "eval_m"))


def _check_u_onis(sec: dict, key: str) -> None:
    if sec["d_model"] % sec["n_heads"]:
        _fail(_join(key, "d_model"), sec["d_model"], f"must be a multiple of n_heads = {sec['n_heads']}")


def _check_dt(sec: dict, key: str) -> None:
    if sec["embed_dim"] % sec["n_heads"]:
        _fail(_join(key, "embed_dim"), sec["embed_dim"], f"must be a multiple of n_heads = {sec['n_heads']}")


def _check_domain_clip(sec: dict, key: str) -> None:
    resnet = sec["vision_arch"] == "resnet"
    for w in ("text_width",) + (() if resnet else ("vision_width",)):
        if sec[w] % 64:
            _fail(_join(key, w), sec[w], "must be a multiple of 64 (64-dim attention heads)")
    if resnet and (sec["vision_width"] % 2 or sec["image_size"] % 32):
        _fail(_join(key, "image_size"), sec["image_size"], "resnet: must be a multiple of 32 (and vision_width even)")
    if not resnet and sec["image_size"] % sec["patch_size"]:
        _fail(_join(key, "patch_size"), sec["patch_size"], f"must divide image_size = {sec['image_size']}")


_lr = Float(0.0, 1.0, min_exclusive=True)
_batch = Int(1, 1 << 16)
_layers = Int(1, 64)
_hidden = Int(1, 1 << 14)
_act = Str(ACTIVATIONS)
_mlp = lambda **extra: Section({"n_layers": _layers, "hidden": _hidden, "activation": _act, "lr": _lr, **extra})  # noqa: E731

SCHEMA = Section({
    "profile": Str(),
    "env": Section({
        "subtasks": List(Str(SUBTASK_NAMES), min_len=1, max_len=10, unique=True),
        "max_steps_per_subtask": Int(10, 10_000),
        "w_scale": Float(0.0, 1.0),
        "jitter": Float(0.0, 0.2),
        "camera": Str(CAMERAS),
    }),
    "dynamics": Section({
        "train_m": List(Float(-1.0, 1.0), min_len=1, max_len=64, unique=True),
        "levels": Section({lv: _interval(0.0, 10.0) for lv in LEVELS}),
        "eval_m": _interval(-1.0, 1.0),
    }, validator=_check_dynamics),
    "data": Section({
        "episodes_per_task": Int(1, 1000),
        "annotated_episodes": Int(1, 10_000),
        "eval_demos_per_task": Int(1, 1000),
        "val_demos_per_task": Int(1, 1000),
        "render_size": Int(choices=RENDER_SIZES),
        "frame_stride": Int(1, 100),
        "seed": Int(0, 2**31 - 1),
        "config_ids": List(Int(0, 63), min_len=1, unique=True),
        # optional: restrict the train tasks (ids into onis.envs.TASKS, subset of TRAIN_TASK_IDS)
        "task_ids": Opt(List(Int(0, 23), min_len=1, unique=True)),
    }),
    "clip": Section({  # onis/clip: backbones, embeddings, the domain backbone's pretraining
        "backbone": Str(("auto", "openai", "domain", "random")),
        "openai_model": Str(),                 # open_clip config of the openai backbone
        "openai_hf_hub": Str(),                # Hugging Face repo of its weights
        "openai_path": Opt(Str()),             # local checkpoint file or folder (optional)
        "precision": Str(("auto", "fp32", "bf16")),
        "embed_batch": _batch,
        "domain": Section({
            "clips_per_subtask": Int(1, 100_000),
            "heldout_fraction": Float(0.0, 0.9),
            "max_prefix": Int(0, 9),
            "frame_stride": Int(1, 100),
            "seed": Int(0, 2**31 - 1),
            "vision_arch": Str(("vit", "resnet")),
            "image_size": Int(choices=(32, 48, 64, 96, 112, 128, 160, 224)),
            "patch_size": Int(2, 64),
            "vision_width": Int(8, 2048),
            "vision_layers": _layers,
            "text_width": Int(64, 2048),
            "text_layers": _layers,
            "embed_dim": Int(16, 2048),
            "epochs": Int(1, 10_000),
            "batch_size": _batch,
            "lr": _lr,
            "weight_decay": Float(0.0, 1.0),
            "warmup_steps": Int(0, 1_000_000),
        }, validator=_check_domain_clip),
    }),
    "skills": Section({
        "seed": Int(0, 2**31 - 1),
        "s_onis": Section({
            "batch_size": _batch,
            "prompt_tokens": Int(1, 77),
            "prompt_dim": Int(1, 4096),
            "clip_frames": Int(1, 1000),
            "contrastive_alpha": Float(0.0, 100.0, min_exclusive=True),
            "lr": _lr,
            "steps": Int(1, 10_000_000),
            "label_at": Str(("start", "middle")),
            "sequence": Str(("segment", "sticky", "argmax")),
            "switch_penalty": Float(0.0, 1000.0),
        }),
        "u_onis": Section({
            "batch_size": _batch,
            "encoder": Str(("causal_transformer",)),
            "n_layers": _layers,
            "n_heads": Int(1, 64),
            "codebook_size": Int(1, 4096),
            "codebook_dim": Int(1, 4096),
            "lr": _lr,
            "subtraj_len": Int(1, 1000),
            "contrastive_alpha": Float(0.0, 100.0, min_exclusive=True),
            "d_model": Int(4, 4096),
            "video_tokens": Int(1, 256),
            "bc_layers": _layers,
            "bc_hidden": _hidden,
            "vq_beta": Float(0.0, 10.0),
            "negatives": Int(0, 100_000),
            "steps": Int(1, 10_000_000),
        }, validator=_check_u_onis),
        "decoder": _mlp(done_window=Int(0, 100), batch_size=_batch, steps=Int(1, 10_000_000)),
        # ours: the S-OnIS video decoding candidates scored on the VALIDATION demos (eval_skills)
        "selection": Section({
            "sequence": List(Str(("segment", "sticky", "argmax")), min_len=1, unique=True),
            "switch_penalty": List(Float(0.0, 1000.0), min_len=1, unique=True),
        }),
    }),
    "dynamics_encoder": Section({
        "batch_size": _batch,
        "n_fc_layers": _layers,
        "recurrent": Str(("lstm", "gru")),
        "activation": _act,
        "codebook_size": Int(1, 4096),
        "codebook_dim": Int(1, 4096),
        "lr": _lr,
        "subtraj_len": Int(1, 1000),
        "hidden": _hidden,
        "input_dims": Int(1, 1000),
        "contrastive": Bool(),
        "vq": Bool(),
        "recon": Bool(),
        "pair_strategy": Str(PAIR_STRATEGIES),
        "pair_n": Int(1, 100_000),
        "contrastive_alpha": Float(0.0, 100.0, min_exclusive=True),
        "decoder": _mlp(),
    }),
    "skill_transfer": Section({"batch_size": _batch, "n_layers": _layers, "hidden": _hidden,
                               "activation": _act, "lr": _lr, "steps": Int(1, 10_000_000),
                               "seed": Int(0, 2**31 - 1)}),
    "baselines": Section({
        "seed": Int(0, 2**31 - 1),
        "bcz": Section({"batch_size": _batch, "n_layers": _layers, "hidden": _hidden,
                        "subtraj_len": Int(1, 1000), "lr": _lr, "policy_layers": _layers,
                        "policy_hidden": _hidden, "action_history_dropout": Float(0.0, 1.0),
                        "steps": Int(1, 10_000_000)}),
        "dt": Section({"batch_size": _batch, "n_layers": _layers, "embed_dim": Int(1, 4096),
                       "n_heads": Int(1, 64), "dropout": Float(0.0, 0.99), "lr": _lr,
                       "context_len": Int(1, 1000), "return_bins": Int(2, 1000),
                       "expert_kappa": Float(0.0, 1000.0), "steps": Int(1, 10_000_000)},
                      validator=_check_dt),
        "spirl": Section({"batch_size": _batch, "encoder_fc_layers": _layers, "encoder": Str(("lstm", "gru")),
                          "n_layers": _layers, "hidden": _hidden, "subtraj_len": Int(1, 1000),
                          "skill_dim": Int(1, 4096), "lr": _lr, "prior_layers": _layers,
                          "prior_hidden": _hidden, "beta": Float(0.0, 100.0), "steps": Int(1, 10_000_000)}),
    }),
    "evaluation": Section({
        "episodes_per_cell": Int(1, 100_000),
        "K": List(Int(1, 10), min_len=1, unique=True),
        "levels": List(Str(LEVELS), min_len=1, unique=True),
        "seed": Int(0, 2**31 - 1),
        "tasks": Int(1, 8),
        "batch": Int(1, 4096),
        "decoder_threshold": Float(0.0, 1.0, min_exclusive=True),
        "min_skill_steps": Int(0, 10_000),
        "unseen_m": _interval(-5.0, 5.0),
    }),
})
# `profiles` is handled separately (a mapping name -> partial override of SCHEMA).
TOP_LEVEL_KEYS = tuple(SCHEMA.fields) + ("profiles",)


def _cross_checks(d: dict) -> None:
    n = len(d["dynamics"]["train_m"])
    for i, c in enumerate(d["data"]["config_ids"]):
        if c >= n:
            _fail(f"data.config_ids[{i}]", c, f"must be in [0, {n - 1}] (index into dynamics.train_m)")


# --------------------------------------------------------------------------- Config
class Node(Mapping):
    """Read-only view of a nested dict with attribute access."""

    __slots__ = ("_d", "_key")

    def __init__(self, d: Mapping, key: str = ""):
        object.__setattr__(self, "_d", d)
        object.__setattr__(self, "_key", key)

    def __getitem__(self, k):
        v = self._d[k]
        return Node(v, _join(self._key, k)) if isinstance(v, Mapping) else v

    def __getattr__(self, k):
        if k.startswith("_"):
            raise AttributeError(k)
        try:
            return self[k]
        except KeyError:
            raise AttributeError(f"no config key '{_join(self._key, k)}'") from None

    def __setattr__(self, k, v):
        raise AttributeError("config is read-only")

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)

    def __repr__(self):
        return f"Node({self._key or '<root>'}: {self._d!r})"

    def to_dict(self) -> dict:
        return copy.deepcopy(dict(self._d))


class Config(Node):
    """The resolved configuration of one profile."""

    __slots__ = ("profile", "path", "hash")

    def __init__(self, values: dict, profile: str, path: str):
        super().__init__(values)
        object.__setattr__(self, "profile", profile)
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "hash", config_hash(values))

    def get(self, dotted: str, default: Any = KeyError):  # type: ignore[override]
        """``cfg.get("data.render_size")``."""
        cur: Any = self._d
        for part in dotted.split("."):
            if not isinstance(cur, Mapping) or part not in cur:
                if default is KeyError:
                    raise KeyError(dotted)
                return default
            cur = cur[part]
        return copy.deepcopy(cur)

    def section_hash(self, keys) -> str:
        """Hash of the given dotted keys' values (what a stage reads)."""
        return config_hash({k: self.get(k) for k in sorted(keys)})

    def flat(self) -> dict[str, Any]:
        """Flattened ``{"data.render_size": 112, ...}`` (lists as JSON)."""
        out: dict[str, Any] = {}

        def rec(d, prefix):
            for k, v in d.items():
                key = _join(prefix, k)
                if isinstance(v, Mapping):
                    rec(v, key)
                else:
                    out[key] = json.dumps(v) if isinstance(v, list) else v

        rec(self._d, "")
        return out

    def __repr__(self):
        return f"Config(profile={self.profile!r}, hash={self.hash[:12]}, path={self.path!r})"


def config_hash(values: Any) -> str:
    blob = json.dumps(values, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()


# --------------------------------------------------------------------------- loading
def deep_merge(base: Mapping, override: Mapping) -> dict:
    """Dicts merge key by key; anything else in ``override`` replaces."""
    out = copy.deepcopy(dict(base))
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def read_params(path: str | os.PathLike = "params.yaml") -> dict:
    try:
        with open(path) as f:
            raw = yaml.safe_load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such parameter file") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: must be a mapping at the top level")
    return raw


def profile_names(raw: Mapping) -> list[str]:
    profs = raw.get("profiles") or {}
    return list(profs) if isinstance(profs, Mapping) else []


def parse_overrides(items) -> dict:
    """``["a.b=1", "c=[x, y]"]`` -> ``{"a.b": 1, "c": ["x", "y"]}`` (values parsed as YAML)."""
    import yaml

    out: dict = {}
    for it in items or ():
        key, sep, val = str(it).partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--set {it!r}: expected KEY=VALUE, e.g. skills.seed=1")
        out[key.strip()] = yaml.safe_load(val) if val.strip() else None
    return out


def apply_overrides(values: dict, overrides: Mapping) -> dict:
    """Set dotted keys (``--set``) on a merged params dict; the key must exist."""
    out = copy.deepcopy(values)
    for dotted, v in overrides.items():
        d = out
        parts = dotted.split(".")
        for i, part in enumerate(parts):
            if not isinstance(d, dict) or part not in d:
                where = ".".join(parts[:i]) or "the top level"
                allowed = sorted(d) if isinstance(d, dict) else []
                raise ConfigError(f"--set {dotted}: unknown key '{part}' under {where} (allowed: {', '.join(allowed)})")
            if i == len(parts) - 1:
                d[part] = v
            else:
                d = d[part]
    return out


def resolve(raw: Mapping, profile: str | None = None, path: str = "params.yaml",
            overrides: Mapping | None = None) -> Config:
    """Validate the raw params dict and apply ``profile``, then ``overrides`` (dotted keys,
    ``onis ... --set key=value``), validated like the file (see module docstring)."""
    try:
        for k in raw:
            if k not in TOP_LEVEL_KEYS:
                raise ConfigError(f"unknown key '{k}' (allowed: {', '.join(sorted(TOP_LEVEL_KEYS))})")
        profiles = raw.get("profiles")
        if not isinstance(profiles, Mapping):
            raise ConfigError(f"profiles = {profiles!r}: must be a mapping of profile name -> overrides "
                              f"(required: {', '.join(REQUIRED_PROFILES)})")
        for name in REQUIRED_PROFILES:
            if name not in profiles:
                raise ConfigError(f"missing key 'profiles.{name}' (required: {', '.join(REQUIRED_PROFILES)})")
        for name, over in profiles.items():
            if not isinstance(name, str) or not name.isidentifier():
                _fail(f"profiles.{name}", name, "profile names must be identifiers")
            over = over or {}
            if "profile" in over or "profiles" in over:
                raise ConfigError(f"profiles.{name}: a profile may not set 'profile' or 'profiles'")
            SCHEMA.check_partial(over, f"profiles.{name}")
        chosen = profile or os.environ.get(PROFILE_ENV) or raw.get("profile")
        if chosen not in profiles:
            src = "--profile" if profile else (PROFILE_ENV if os.environ.get(PROFILE_ENV) else "profile")
            raise ConfigError(f"{src} = {chosen!r}: must be one of {list(profiles)}")
        base = {k: v for k, v in raw.items() if k != "profiles"}
        # the chosen profile first, then every other one: a broken profile fails at once
        for name in [chosen] + [n for n in profiles if n != chosen]:
            merged = deep_merge(base, profiles[name] or {})
            merged["profile"] = name
            if name == chosen and overrides:
                merged = apply_overrides(merged, overrides)
            try:
                checked = SCHEMA.check(merged, "")
                _cross_checks(checked)
            except ConfigError as e:
                raise ConfigError(f"{path} (profile {name}): {e}") from None
            if name == chosen:
                values = checked
    except ConfigError as e:
        msg = str(e)
        if not msg.startswith(path):
            msg = f"{path}: {msg}"
        raise ConfigError(msg) from None
    return Config(values, chosen, str(path))


def load_config(path: str | os.PathLike = "params.yaml", profile: str | None = None,
                overrides: Mapping | None = None) -> Config:
    """Load, override with the profile and ``overrides``, validate.  Raises :class:`ConfigError`."""
    return resolve(read_params(path), profile=profile, path=str(path), overrides=overrides)


__all__ = ["Config", "ConfigError", "load_config", "resolve", "read_params", "config_hash", "parse_overrides",
           "apply_overrides",
           "deep_merge", "SCHEMA", "LEVELS", "RENDER_SIZES", "PROFILE_ENV"]
