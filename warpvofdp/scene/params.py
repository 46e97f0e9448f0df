"""Named, typed, validated parameters of a case file.

A case declares ``PARAMETERS = (Param(...), ...)``; the CLI's
``--set name=value`` overrides them and ``--params`` lists them.  A dotted name
sets a field of the scene the case built (``--set numerics.precision=float64``):
:func:`apply_scene_overrides`, converted to the field's annotated type and
validated by the scene itself.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Literal, Sequence


class ParameterError(ValueError):
    """A bad ``--set``: unknown name, unparsable or out-of-range value."""

    def __init__(self, name: str, reason: str):
        self.name = name
        super().__init__(f"{name}: {reason}")


@dataclass(frozen=True)
class Param:
    """One case parameter.

    ``kind`` is int, float, str or bool; ``minimum``/``maximum`` bound it,
    ``exclusive_minimum`` makes the lower bound strict (a density must be > 0);
    ``choices`` restricts a str.  ``unit`` is an SI unit string ("-" if none).
    """

    name: str
    default: Any
    unit: str = "-"
    help: str = ""
    kind: type = float
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple | None = None

    def parse(self, text: str) -> Any:
        if self.kind is bool:
            low = text.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ParameterError(self.name, f"expected true/false (got {text!r})")
        try:
            value = self.kind(text)
        except ValueError:
            raise ParameterError(self.name, f"expected {self.kind.__name__} (got {text!r})") from None
        self.check(value)
        return value

    def check(self, value: Any) -> None:
        if self.kind is float and not math.isfinite(value):
            raise ParameterError(self.name, f"must be finite (got {value!r})")
        if self.minimum is not None:
            if self.exclusive_minimum and not value > self.minimum:
                raise ParameterError(self.name, f"must be > {self.minimum} {self.unit} (got {value!r})")
            if not self.exclusive_minimum and not value >= self.minimum:
                raise ParameterError(self.name, f"must be >= {self.minimum} {self.unit} (got {value!r})")
        if self.maximum is not None and not value <= self.maximum:
            raise ParameterError(self.name, f"must be <= {self.maximum} {self.unit} (got {value!r})")
        if self.choices is not None and value not in self.choices:
            raise ParameterError(self.name, f"must be one of {', '.join(map(str, self.choices))} (got {value!r})")


def split_overrides(overrides: dict[str, str]) -> tuple[dict[str, str], dict[str, str]]:
    """(case parameters, scene fields): a dotted name is a scene field."""
    case = {k: v for k, v in overrides.items() if "." not in k}
    return case, {k: v for k, v in overrides.items() if "." in k}


def resolve(params: Sequence[Param], overrides: dict[str, str]) -> SimpleNamespace:
    """Defaults of ``params`` with ``overrides`` (name -> text) parsed in."""
    by_name = {p.name: p for p in params}
    values = {p.name: p.default for p in params}
    for name, text in overrides.items():
        if name not in by_name:
            valid = ", ".join(sorted(by_name)) or "(none)"
            raise ParameterError(name, f"unknown parameter; valid names: {valid} (or a scene field such as "
                                       f"numerics.precision: see --params)")
        values[name] = by_name[name].parse(text)
    return SimpleNamespace(**values)


def parse_assignments(items: Sequence[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ParameterError(item, "expected name=value")
        if name.strip() in out:
            raise ParameterError(name.strip(), f"set twice ({out[name.strip()]!r} and {value.strip()!r})")
        out[name.strip()] = value.strip()
    return out


def describe(params: Sequence[Param]) -> str:
    """A table of the parameters for ``--params``."""
    rows = [("name", "default", "unit", "description")]
    for p in params:
        rows.append((p.name, repr(p.default), p.unit, p.help))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    return "\n".join(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:<{widths[2]}}  {r[3]}" for r in rows)


# ---- scene fields: `--set numerics.pressure_preconditioner=slab` ------------------------------------

def _hints(cls) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # noqa: BLE001 - an unresolvable annotation: that field is not settable
        return {}


def _settable(hint) -> bool:
    """True for the leaf types a scene override can convert text to."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint in (float, int, bool, str) or origin is Literal:
        return True
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        return len(rest) == 1 and _settable(rest[0])
    return origin is tuple and len(args) == 3 and all(a is float for a in args)


def _dataclass_of(hint):
    """The dataclass type of ``X`` or ``X | None`` (None for anything else)."""
    if dataclasses.is_dataclass(hint):
        return hint
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(rest) == 1 and dataclasses.is_dataclass(rest[0]):
            return rest[0]
    return None


def _type_text(hint) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return "|".join(map(str, args))
    if origin in (typing.Union, types.UnionType):
        return " or ".join("none" if a is type(None) else _type_text(a) for a in args)
    if origin is tuple:
        return "x,y,z"
    return getattr(hint, "__name__", str(hint))


def scene_fields(scene) -> dict[str, tuple[Any, Any]]:
    """Every field of ``scene`` that ``--set PATH=VALUE`` can set: dotted path -> (type hint,
    current value).  Nested dataclasses are walked (``numerics``, ``time``, ``output``,
    ``surface``, ``vof``, ``particles.numerics``, ...); an absent optional part whose type can
    be built from defaults (e.g. ``surface``) lists the fields of its defaults."""
    out: dict[str, tuple[Any, Any]] = {}

    def walk(obj, cls, prefix: str) -> None:
        hints = _hints(cls)
        for f in dataclasses.fields(cls):
            hint = hints.get(f.name)
            if hint is None:
                continue
            value = getattr(obj, f.name) if obj is not None else _default_of(f)
            path = f"{prefix}{f.name}"
            if _settable(hint):
                out[path] = (hint, value)
                continue
            sub = _dataclass_of(hint)
            if sub is None:
                continue
            if value is not None and dataclasses.is_dataclass(value):
                walk(value, type(value), path + ".")
            elif value is None and _buildable(sub):
                walk(None, sub, path + ".")

    walk(scene, type(scene), "")
    return out


def _default_of(f):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _buildable(cls) -> bool:
    """True when ``cls()`` needs no argument (an absent optional part can then be set field by field)."""
    return all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
               for f in dataclasses.fields(cls))


def _convert(path: str, hint, text: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if type(None) in args and text.strip().lower() in ("none", "null", ""):
            return None
        return _convert(path, rest[0], text)
    if origin is Literal:
        if text not in args:
            raise ParameterError(path, f"must be one of {', '.join(map(str, args))} (got {text!r})")
        return text
    if origin is tuple:
        parts = [s for s in text.replace(" ", "").split(",") if s]
        try:
            vec = tuple(float(s) for s in parts)
        except ValueError:
            vec = ()
        if len(vec) != 3:
            raise ParameterError(path, f"expected three numbers x,y,z (got {text!r})")
        return vec
    return Param(path, None, kind=hint).parse(text) if hint is not float else _float(path, text)


def _float(path: str, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ParameterError(path, f"expected float (got {text!r})") from None


def _replace_path(obj, cls, names: list[str], value: Any):
    """``obj`` (an instance of dataclass ``cls``, or None: built from defaults) with the field
    at ``names`` set to ``value``; each level rebuilt with ``dataclasses.replace``, so each
    validates itself."""
    head, rest = names[0], names[1:]
    if obj is None:
        obj = cls()
    if not rest:
        return dataclasses.replace(obj, **{head: value})
    sub_cls = _dataclass_of(_hints(cls)[head])
    current = getattr(obj, head)
    return dataclasses.replace(obj, **{head: _replace_path(current, type(current) if current is not None
                                                           else sub_cls, rest, value)})


def apply_scene_overrides(scene, overrides: dict[str, str]):
    """``scene`` with every dotted ``path -> text`` of ``overrides`` converted to the field's type
    and set (ParameterError naming the valid paths for an unknown one; SceneError from the
    scene's own validation for a bad value)."""
    if not overrides:
        return scene
    fields = scene_fields(scene)
    for path, text in overrides.items():
        if path not in fields:
            group = path.rpartition(".")[0]
            near = [p for p in fields if p.rpartition(".")[0] == group]
            if near:
                raise ParameterError(path, f"unknown scene field; valid names in {group}: {', '.join(near)}")
            tops = sorted({p.partition(".")[0] + (".*" if "." in p else "") for p in fields})
            raise ParameterError(path, f"unknown scene field; valid names: {', '.join(tops)} (--params lists all)")
        hint, _ = fields[path]
        scene = _replace_path(scene, type(scene), path.split("."), _convert(path, hint, text))
    return scene


def describe_scene_fields(scene) -> str:
    """A table of the scene fields for ``--params`` (path, current value, type)."""
    rows = [("scene field", "value", "type")]
    for path, (hint, value) in scene_fields(scene).items():
        rows.append((path, repr(value), _type_text(hint)))
    widths = [max(len(r[i]) for r in rows) for i in range(2)]
    return "\n".join(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]}" for r in rows)
