"""The building blocks of the params schema: value specs (``Int``, ``Float``, ``Str``, ``Bool``,
``List``, ``Opt``, ``Section``) and :class:`Params`, the base of the typed section dataclasses
of :mod:`onis.params`.

A section is a frozen dataclass whose fields are named exactly as the keys of its
``params.yaml`` section; each field carries its spec (``param(Int(1, 64))``) or is itself a
section.  ``Params.schema()`` derives the validating :class:`Section` from the fields (one
declaration per key), ``Params.build(d)`` fills the dataclass from a checked dict, and a
section's cross-field checks live in its ``validate()`` (run on construction; a failure
names the key relative to the section, :class:`Section` adds the section's own key).
"""
from __future__ import annotations

import copy
import dataclasses
import json
import math
import typing
from dataclasses import dataclass
from typing import Any, Mapping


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
    ascending: bool = False       # strictly increasing (e.g. bin edges)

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
        if self.ascending and any(b <= a for a, b in zip(out, out[1:])):
            _fail(key, value, "items must be strictly increasing")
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
    params: type | None = None   # the Params dataclass the section fills (its validate() runs here)

    def check(self, value, key):
        if not isinstance(value, Mapping):
            _fail(key, value, f"must be a mapping with keys {sorted(self.fields)}")
        _unknown_keys(value, self.fields, key)
        required = [k for k, s in self.fields.items() if not isinstance(s, Opt)]
        missing = [k for k in required if k not in value]
        if missing:
            raise ConfigError(f"missing key '{_join(key, missing[0])}' (required: {', '.join(sorted(required))})")
        out = {k: self.fields[k].check(value[k], _join(key, k)) for k in self.fields if k in value}
        if self.params is not None:
            try:
                self.params.build(out)
            except ConfigError as e:
                raise ConfigError(_join(key, str(e))) from None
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


def interval(lo: float, hi: float) -> List:
    return List(Float(lo, hi), length=2)


def ordered_interval(value: list, key: str) -> None:
    if value[0] > value[1]:
        _fail(key, value, "must be [low, high] with low <= high")


# --------------------------------------------------------------------------- typed sections
def param(spec: Spec, doc: str = ""):
    """A params key of a :class:`Params` section: its spec (and a doc line)."""
    default = None if isinstance(spec, Opt) else dataclasses.MISSING
    return dataclasses.field(default=default, metadata={"spec": spec, "doc": doc})


class Params:
    """Base of the typed params sections (frozen dataclasses; see the module docstring)."""

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Cross-field checks; raise via :func:`fail` with the key relative to the section."""

    @classmethod
    def _nested(cls) -> dict[str, type]:
        """{field: its Params class} of the nested sections (resolved once per class: resolving
        the annotations is most of the cost of building a config)."""
        cached = cls.__dict__.get("_nested_cache")
        if cached is None:
            hints = typing.get_type_hints(cls)
            cached = {f.name: hints[f.name] for f in dataclasses.fields(cls) if "spec" not in f.metadata}
            setattr(cls, "_nested_cache", cached)
        return cached

    @classmethod
    def schema(cls) -> Section:
        nested = cls._nested()
        fields = {f.name: nested[f.name].schema() if f.name in nested else f.metadata["spec"]
                  for f in dataclasses.fields(cls)}
        return Section(fields, params=cls)

    @classmethod
    def build(cls, d: Mapping):
        """The section filled from a checked dict (nested sections too; absent optional keys -> None)."""
        nested = cls._nested()
        kw = {k: (nested[k].build(v) if k in nested else v) for k, v in d.items()}
        return cls(**kw)

    def to_dict(self) -> dict:
        """The plain values, as ``Config.get`` gives them (an absent optional key stays absent)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None and isinstance(f.metadata.get("spec"), Opt):
                continue
            out[f.name] = v.to_dict() if isinstance(v, Params) else copy.deepcopy(v)
        return out

    def items(self):
        return ((f.name, getattr(self, f.name)) for f in dataclasses.fields(self))


def fail(key: str, value: Any, why: str) -> None:
    """Raise the ConfigError of a cross-field check (``key`` relative to the section)."""
    _fail(key, value, why)


def section(cls):
    """Decorator: a :class:`Params` section (a frozen, keyword-only dataclass)."""
    return dataclass(frozen=True, kw_only=True)(cls)
