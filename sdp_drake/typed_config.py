"""Typed mappings from YAML: a dataclass filled from a dict, every key and type checked.

Recipes and training configs are hand-written files; a mistyped key or a wrong type must fail
with one line naming the file, the key and what was expected, before any work starts (as
Drake's ``yaml_load_typed`` does for scenarios). Also parses ``key=value`` overrides.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, TypeVar, Union

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A recipe or config file that does not fit its schema; the message is one line."""


def check_count(name: str, value: Any) -> int:
    """``value`` if it is an integer >= 0 (not a bool); ValueError naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return value


def check_at_least(name: str, value: float, low: float, meaning: str) -> float:
    """``value`` if it is a finite number >= ``low`` (``meaning`` says what ``low`` is);
    ValueError naming ``name`` otherwise."""
    if not (value >= low and math.isfinite(value)):
        raise ValueError(f"{name} must be a number >= {low:g} ({meaning}), got {value}")
    return value


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """The top-level mapping of a YAML file; ConfigError for a missing file, bad YAML or a non-mapping."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top, got {type(data).__name__}")
    return data


def load_layered_yaml(path: str | Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A YAML mapping whose optional ``base: OTHER.yaml`` (relative to this file's folder) is
    loaded first and then updated by this file's entries, section by section, so that a config
    can say only how it differs from another."""
    path = Path(path)
    if path.resolve() in _seen:
        raise ConfigError(f"{path}: base chain loops back to itself")
    raw = load_yaml_mapping(path)
    base = raw.pop("base", None)
    if base is None:
        return raw
    if not isinstance(base, str):
        raise ConfigError(f"{path}: base: expected the path of another config, got {base!r}")
    return deep_merge(load_layered_yaml(path.parent / base, (*_seen, path.resolve())), raw)


def deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``top``; nested mappings are merged key by key, anything else replaced."""
    out = _deep_copy(base)
    for k, v in top.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else _deep_copy(v)
    return out


def unknown_key_message(key: str, known: list[str]) -> str:
    """``unknown key 'x'`` with the closest known key suggested, for misspellings."""
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else f"; known keys: {', '.join(sorted(known))}"
    return f"unknown key {key!r}{hint}"


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is not None:
        args = ", ".join(_type_name(a) for a in typing.get_args(tp) if a is not Ellipsis)
        return f"{origin.__name__}[{args}]"
    return "null" if tp is type(None) else getattr(tp, "__name__", str(tp))


_FLOAT_LITERAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)[eE][+-]?\d+")


def coerce(value: Any, tp: Any, where: str) -> Any:
    """``value`` checked against the annotation ``tp`` (int, float, bool, str, None, Optional,
    a dataclass, list / tuple / dict of those); lists become tuples where ``tp`` is a tuple. ConfigError if
    it does not fit. An int is accepted for a float; a bool is never accepted for a number."""
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        for option in typing.get_args(tp):
            try:
                return coerce(value, option, where)
            except ConfigError:
                continue
        raise ConfigError(f"{where}: expected {_type_name(tp)}, got {value!r}")
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        return value if isinstance(value, tp) else from_mapping(tp, value, where)
    if tp is type(None):
        if value is None:
            return None
    elif tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str) and _FLOAT_LITERAL.fullmatch(value.strip()):
            return float(value)  # YAML 1.1 reads 1e-4 (no dot before the exponent) as text
    elif tp is str:
        if isinstance(value, str):
            return value
    elif origin in (list, tuple):
        if isinstance(value, (list, tuple)):
            args = typing.get_args(tp)
            if origin is tuple and args and args[-1] is not Ellipsis:
                if len(value) != len(args):
                    raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
                items = [coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args))]
            else:
                item_tp = args[0] if args else Any
                items = [coerce(v, item_tp, f"{where}[{i}]") for i, v in enumerate(value)]
            return tuple(items) if origin is tuple else items
    elif origin is dict:
        if isinstance(value, dict):
            key_tp, value_tp = typing.get_args(tp) or (Any, Any)
            return {coerce(k, key_tp, where): coerce(v, value_tp, f"{where}.{k}") for k, v in value.items()}
    else:
        raise TypeError(f"coerce: unsupported annotation {tp!r}")
    raise ConfigError(f"{where}: expected {_type_name(tp)}, got {value!r}")


def from_mapping(cls: type[T], mapping: dict[str, Any], where: str) -> T:
    """An instance of the dataclass ``cls`` from ``mapping``: unknown keys, missing required
    keys and mistyped values raise ConfigError naming ``where`` and the key."""
    if not isinstance(mapping, dict):
        raise ConfigError(f"{where}: expected a mapping, got {mapping!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}  # type: ignore[arg-type]
    for key in mapping:
        if key not in fields:
            raise ConfigError(f"{where}: {unknown_key_message(str(key), list(fields))}")
    missing = [name for name, f in fields.items() if name not in mapping
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"{where}: missing required key {missing[0]!r}")
    values = {k: coerce(v, hints[k], f"{where}: {k}") for k, v in mapping.items()}
    return cls(**values)


def parse_override(item: str) -> tuple[list[str], Any]:
    """``a.b=VALUE`` as (["a", "b"], the value parsed as YAML: 3, 0.5, true, [1, 2], text)."""
    key, sep, text = item.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"override {item!r}: expected KEY=VALUE")
    try:
        value = yaml.safe_load(text) if text.strip() else ""
    except yaml.YAMLError:
        value = text
    return key.strip().split("."), value


def apply_overrides(mapping: dict[str, Any], items: list[str]) -> dict[str, Any]:
    """A copy of the nested ``mapping`` with each ``a.b=VALUE`` override set (nested keys created)."""
    out = _deep_copy(mapping)
    for item in items:
        keys, value = parse_override(item)
        node = out
        for k in keys[:-1]:
            child = node.setdefault(k, {})
            if not isinstance(child, dict):
                raise ConfigError(f"override {item!r}: {k!r} is not a section")
            node = child
        node[keys[-1]] = value
    return out


def _deep_copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _deep_copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_deep_copy(v) for v in value]
    return value
