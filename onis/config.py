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

The schema is :mod:`onis.params`: one typed section dataclass per params.yaml section,
fields named as the keys (a new key is one field there and one line in params.yaml).
The resolved config is a :class:`Config`: ``cfg.<section>`` is the typed section, the
dotted ``get`` and ``flat`` read the plain values, and ``hash`` is the sha256 of their
canonical JSON.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from typing import Any, Mapping

import yaml

from onis.constants import LEVELS
from onis.params import RENDER_SIZES, SCHEMA, OnisParams
from onis.spec import ConfigError, Section, _fail, _join

PROFILE_ENV = "ONIS_PROFILE"
REQUIRED_PROFILES = ("tiny", "quick", "paper")
# `profiles` is handled here (a mapping name -> partial override of SCHEMA)
TOP_LEVEL_KEYS = tuple(SCHEMA.fields) + ("profiles",)


# --------------------------------------------------------------------------- Config
class Config:
    """The resolved configuration of one profile: ``cfg.<section>`` is the typed section
    (:mod:`onis.params`, fields named as the keys); ``get``/``flat``/``hash`` read the plain values."""

    __slots__ = ("_d", "_params", "profile", "path", "hash")

    def __init__(self, values: dict, profile: str, path: str):
        object.__setattr__(self, "_d", values)
        object.__setattr__(self, "_params", OnisParams.build(values))
        object.__setattr__(self, "profile", profile)
        object.__setattr__(self, "path", path)
        object.__setattr__(self, "hash", config_hash(values))

    def __getattr__(self, k):
        if k.startswith("_"):
            raise AttributeError(k)
        try:
            return getattr(self._params, k)
        except AttributeError:
            raise AttributeError(f"no config section '{k}'") from None

    def __setattr__(self, k, v):
        raise AttributeError("config is read-only")

    def get(self, dotted: str, default: Any = KeyError):
        """``cfg.get("data.render_size")``: the plain value (a dict for a section), a copy."""
        cur: Any = self._d
        for part in dotted.split("."):
            if not isinstance(cur, Mapping) or part not in cur:
                if default is KeyError:
                    raise KeyError(dotted)
                return default
            cur = cur[part]
        return copy.deepcopy(cur)

    def to_dict(self) -> dict:
        return copy.deepcopy(self._d)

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


# libyaml's parser where PyYAML has it (the same safe subset, ~10x faster than the pure-Python one)
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_params(path: str | os.PathLike = "params.yaml") -> dict:
    try:
        with open(path) as f:
            raw = yaml.load(f, Loader=_SafeLoader)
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
    """Set dotted keys (``--set``) on a merged params dict; the key must exist in the schema
    (an optional key may be set where the file leaves it out)."""
    out = copy.deepcopy(values)
    for dotted, v in overrides.items():
        d, spec = out, SCHEMA
        parts = dotted.split(".")
        for i, part in enumerate(parts):
            fields = spec.fields if isinstance(spec, Section) else {}
            if not isinstance(d, dict) or part not in fields:
                where = ".".join(parts[:i]) or "the top level"
                raise ConfigError(f"--set {dotted}: unknown key '{part}' under {where} "
                                  f"(allowed: {', '.join(sorted(fields))})")
            spec = fields[part]
            if i == len(parts) - 1:
                d[part] = v
            else:
                d = d.setdefault(part, {})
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
