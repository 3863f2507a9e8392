"""Strict YAML -> typed dataclass loading shared by every layer (no ROS, no torch).

Unknown keys are errors, not silently ignored: a typo in a config file must fail loudly
with the dotted path of the offending key.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or key is invalid (unknown key, wrong type, bad value)."""


def did_you_mean(name: str, choices: Any, prefix: str = "") -> str:
    """`` (did you mean 'x'?)`` naming the choice closest to ``name`` (as ``prefix + x``), or ''
    when none is close."""
    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {prefix + close[0]!r}?)" if close else ""


def _nested_paths(cls: type, prefix: str = "", depth: int = 2) -> list[str]:
    """Dotted paths of the fields of ``cls``'s nested dataclass fields (``algo.lr``, ...)."""
    out: list[str] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        sub = hints.get(f.name)
        if depth and f.init and dataclasses.is_dataclass(sub):
            out += [f"{prefix}{f.name}.{g.name}" for g in dataclasses.fields(sub) if g.init]
            out += _nested_paths(sub, f"{prefix}{f.name}.", depth - 1)
    return out


def _key_hint(cls: type, key: str, fields: list[str], where: str) -> str:
    """Did-you-mean for an unknown key, as a full dotted path: a close field name, else a
    nested field of that (or a close) name (``lr`` at the top of a TrainConfig is ``algo.lr``)."""
    # full dotted paths where ``where`` is one ('algo.model'), not a label ('sweep x.yaml')
    pre = f"{where}." if where and " " not in where else ""
    hint = did_you_mean(key, fields, pre)
    if hint:
        return hint
    tails: dict[str, str] = {}
    for path in _nested_paths(cls):
        tails.setdefault(path.rsplit(".", 1)[-1], path)
    if key in tails:
        return f" (did you mean {pre + tails[key]!r}?)"
    close = difflib.get_close_matches(key, list(tails), n=1, cutoff=0.7)
    return f" (did you mean {pre + tails[close[0]]!r}?)" if close else ""


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(
                f"{where}: expected a mapping for {tp.__name__}, got {type(value).__name__}"
            )
        build = getattr(tp, "from_mapping", None)  # a base class that picks its subclass
        return build(value, where) if build else from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(a, value, where)
            except ConfigError as e:
                errors.append(str(e))
        raise ConfigError("; ".join(errors) or f"{where}: bad value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            hint = did_you_mean(value, args) if isinstance(value, str) else ""
            raise ConfigError(f"{where}: {value!r} is not one of {list(args)}{hint}")
        return value
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
            return tuple(
                _coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value))
            )
        item = args[0] if args else Any
        out = [_coerce(item, v, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple else out
    if origin is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        kt, vt = args if args else (Any, Any)
        return {_coerce(kt, k, where): _coerce(vt, v, f"{where}.{k}") for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; unknown keys and wrong types raise ConfigError."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        hint = "".join(_key_hint(cls, str(k), list(fields), where) for k in unknown[:1])
        raise ConfigError(
            f"{where or cls.__name__}: unknown key(s) {unknown}{hint}; "
            f"valid keys are {sorted(fields)}"
        )
    hints = typing.get_type_hints(cls)
    kwargs = {k: _coerce(hints[k], v, f"{where}.{k}" if where else k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as e:  # missing required fields
        raise ConfigError(f"{where or cls.__name__}: {e}") from None


def _yaml_problem(e: yaml.YAMLError) -> str:
    """A YAML parser error on one line: what is wrong and where."""
    mark = getattr(e, "problem_mark", None)
    problem = getattr(e, "problem", None) or str(e).splitlines()[0]
    return f"{problem}, line {mark.line + 1} column {mark.column + 1}" if mark else problem


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML file into a dict (an empty file is an empty dict)."""
    with open(path, encoding="utf-8") as f:
        try:
            data = yaml.safe_load(f)
        except yaml.YAMLError as e:
            raise ConfigError(f"{path}: not valid YAML ({_yaml_problem(e)})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    return data


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``a.b.c=value`` overrides (value parsed as YAML) to a nested dict, in place."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"override {item!r}: expected key=value")
        key, raw = item.split("=", 1)
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {item!r}: {p} is not a mapping")
        try:
            node[parts[-1]] = yaml.safe_load(raw)
        except yaml.YAMLError as e:
            raise ConfigError(
                f"override {item!r}: the value is not valid YAML ({_yaml_problem(e)})"
            ) from None
    return data
