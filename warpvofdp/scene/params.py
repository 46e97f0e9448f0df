"""Named, typed, validated parameters of a case file.

A case declares ``PARAMETERS = (Param(...), ...)``; the CLI's
``--set name=value`` overrides them and ``--params`` lists them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Sequence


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


def resolve(params: Sequence[Param], overrides: dict[str, str]) -> SimpleNamespace:
    """Defaults of ``params`` with ``overrides`` (name -> text) parsed in."""
    by_name = {p.name: p for p in params}
    values = {p.name: p.default for p in params}
    for name, text in overrides.items():
        if name not in by_name:
            valid = ", ".join(sorted(by_name)) or "(none)"
            raise ParameterError(name, f"unknown parameter; valid names: {valid}")
        values[name] = by_name[name].parse(text)
    return SimpleNamespace(**values)


def parse_assignments(items: Sequence[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ParameterError(item, "expected name=value")
        out[name.strip()] = value.strip()
    return out


def describe(params: Sequence[Param]) -> str:
    """A table of the parameters for ``--params``."""
    rows = [("name", "default", "unit", "description")]
    for p in params:
        rows.append((p.name, repr(p.default), p.unit, p.help))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    return "\n".join(f"{r[0]:<{widths[0]}}  {r[1]:<{widths[1]}}  {r[2]:<{widths[2]}}  {r[3]}" for r in rows)
