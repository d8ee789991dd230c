"""Reading one mapping of a spec's YAML: typed values, with the dotted key path in every error."""

from __future__ import annotations

import math
from typing import Any

from oed.errors import SpecError


class Section:
    """Reads one mapping of the YAML, tracking the key path and the keys used."""

    def __init__(self, data: Any, source: str, path: str) -> None:
        if not isinstance(data, dict):
            raise SpecError(source, path, f"expected a mapping, got {type(data).__name__}")
        self.data, self.source, self.path, self.used = data, source, path, set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> SpecError:
        return SpecError(self.source, self.key(name), message)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = None) -> Any:
        self.used.add(name)
        return self.data.get(name, default)

    def number(self, name: str, default: float | None, *, low: float | None = None,
               high: float | None = None, strict_low: bool = False, integer: bool = False):
        value = self.raw(name, default)
        if value is None and default is None and name not in self.data:
            return None
        kind = "an integer" if integer else "a number"
        if isinstance(value, bool) or not isinstance(value, int | float) or (
                integer and not isinstance(value, int)) or not math.isfinite(value):
            raise self.error(name, f"expected {kind}, got {value!r}")
        if low is not None and (value <= low if strict_low else value < low):
            raise self.error(name, f"expected {kind} {'>' if strict_low else '≥'} {low}, got {value!r}")
        if high is not None and value > high:
            raise self.error(name, f"expected {kind} ≤ {high}, got {value!r}")
        return int(value) if integer else float(value)

    def flag(self, name: str, default: bool) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def choice(self, name: str, default: str, options) -> str:
        value = self.raw(name, default)
        valid = [str(o) for o in options]
        if value not in valid:
            raise self.error(name, f"expected one of {', '.join(valid)}, got {value!r}")
        return value

    def vector(self, name: str, default, length: int | None):
        if name not in self.data and default is None:
            self.used.add(name)
            return None
        value = self.raw(name, default)
        if (not isinstance(value, list | tuple) or (length is not None and len(value) != length)
                or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                           for v in value)):
            size = f"{length} numbers" if length else "numbers"
            raise self.error(name, f"expected a list of {size}, got {value!r}")
        return tuple(float(v) for v in value)

    def text(self, name: str, default: str) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str) or not value:
            raise self.error(name, f"expected a non-empty string, got {value!r}")
        return value

    def section(self, name: str) -> Section:
        return Section(self.raw(name, {}) or {}, self.source, self.key(name))

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            raise SpecError(self.source, self.key(str(unknown[0])),
                            f"unknown key; valid keys here: {', '.join(sorted(self.used))}")
