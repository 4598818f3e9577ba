"""Loading, validating and overriding a parameter set.

A parameter set is a TOML file (see ``parameter_sets/kulesza2010.toml``):
one table per component, each parameter an inline table ``{value, unit,
source}``. :func:`load` refuses unknown keys, missing keys, units of the
wrong dimension and values outside the bounds of :mod:`emulator.model.schema`,
with a message naming the key and the bound. Overrides (from the CLI or from
Python) go through the same checks.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

from emulator.model.schema import OPTIONS, SCHEMA, Spec
from emulator.model.units import UnitError, from_si, to_si

DEFAULT_SET = "kulesza2010"
_META_KEYS = ("name", "description")


class ParameterError(ValueError):
    """A parameter set or override that cannot be used; the message says why."""


@dataclass(frozen=True)
class Quantity:
    """One parameter: its SI value, the unit and value it was given in, its source."""

    si: float
    unit: str
    given: float
    source: str


@dataclass(frozen=True)
class ParameterSet:
    """A validated parameter set. ``values`` maps ``section.key`` to a Quantity."""

    name: str
    values: Mapping[str, Quantity]
    options: Mapping[str, str]
    origin: str
    forced: tuple[str, ...] = field(default=())

    def si(self, name: str) -> float:
        """SI value of ``section.key``."""
        return self.values[name].si

    def option(self, name: str) -> str:
        return self.options[name]

    def with_overrides(
        self, overrides: Mapping[str, object], *, force: bool = False, source: str = "override"
    ) -> ParameterSet:
        """A copy with ``overrides`` applied (see :func:`apply_overrides`)."""
        return apply_overrides(self, overrides, force=force, source=source)


def _where(origin: str, name: str) -> str:
    return f"{origin}: {name}"


def _fmt(x: float) -> str:
    return f"{x:.6g}"


#: How to use a value outside the validity range, by default (the command line's option).
FORCE_HINT = "--force"


def _check_bounds(
    name: str, spec: Spec, si: float, unit: str, origin: str, force: bool, force_hint: str = FORCE_HINT
) -> bool:
    """Raise ParameterError if ``si`` is out of bounds; return True if a soft bound was forced.

    ``force_hint``: what the caller's user writes to accept a value outside the validity range."""
    where = _where(origin, name)
    if not math.isfinite(si):
        raise ParameterError(f"{where} = {si} is not a finite number")
    show = _fmt(from_si(si, unit, spec.dimension))

    def bound(x: float) -> str:
        return f"{_fmt(from_si(x, unit, spec.dimension))} {unit}"

    too_low = si < spec.low if spec.low_inclusive else si <= spec.low
    if too_low:
        op = ">=" if spec.low_inclusive else ">"
        raise ParameterError(f"{where} = {show} {unit} is out of range: must be {op} {bound(spec.low)}")
    if si > spec.high:
        raise ParameterError(f"{where} = {show} {unit} is out of range: must be <= {bound(spec.high)}")
    soft_lo, soft_hi = spec.soft_low, spec.soft_high
    if (soft_lo is not None and si < soft_lo) or (soft_hi is not None and si > soft_hi):
        if not force:
            raise ParameterError(
                f"{where} = {show} {unit} is outside the model's validity range "
                f"{bound(soft_lo or 0.0)} to {bound(soft_hi or math.inf)} (paper: long pipes "
                f"5-10 m); {force_hint} uses it anyway"
            )
        return True
    return False


def _parse_entry(name: str, spec: Spec, entry: object, origin: str, force: bool) -> tuple[Quantity, bool]:
    where = _where(origin, name)
    if not isinstance(entry, dict):
        raise ParameterError(f"{where} must be a table {{ value, unit, source }}, got {entry!r}")
    missing = [k for k in ("value", "unit", "source") if k not in entry]
    if missing:
        raise ParameterError(f"{where} lacks {', '.join(missing)}")
    extra = sorted(set(entry) - {"value", "unit", "source"})
    if extra:
        raise ParameterError(f"{where} has unknown field(s) {', '.join(extra)}")
    value, unit, source = entry["value"], entry["unit"], entry["source"]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{where}.value must be a number, got {value!r}")
    if not isinstance(unit, str) or not isinstance(source, str) or not source.strip():
        raise ParameterError(f"{where}: unit and source must be non-empty strings")
    try:
        si = to_si(float(value), unit, spec.dimension)
    except UnitError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    forced = _check_bounds(name, spec, si, unit, origin, force)
    return Quantity(si=si, unit=unit, given=float(value), source=source), forced


def _check_relations(values: Mapping[str, Quantity], origin: str) -> None:
    """Cross-parameter rules of docs/model.md, Foot brake valve (eq. (32): q3 = q1 - a1 > 0)."""
    for q, a in (("brake_valve.q1", "brake_valve.a1"), ("brake_valve.q2", "brake_valve.a2")):
        if values[q].si <= values[a].si:
            raise ParameterError(
                f"{origin}: {q} = {_fmt(values[q].given)} {values[q].unit} must be greater than "
                f"{a} = {_fmt(values[a].given)} {values[a].unit} (eq. (32): q3 = q1 - a1 > 0)"
            )


def parse(
    document: Mapping[str, object],
    origin: str,
    *,
    force: bool = False,
    schema: Mapping[str, Mapping[str, Spec]] = SCHEMA,
    options_schema: Mapping[str, Mapping[str, tuple[str, ...]]] = OPTIONS,
) -> ParameterSet:
    """Validate a parsed TOML document; ``origin`` names it in messages. ``schema`` and
    ``options_schema`` say what it must hold (by default: the brake's parameter set)."""
    unknown = sorted(set(document) - set(schema) - set(_META_KEYS))
    if unknown:
        raise ParameterError(
            f"{origin}: unknown section(s) {', '.join(unknown)}; expected {', '.join(schema)}"
        )
    values: dict[str, Quantity] = {}
    options: dict[str, str] = {}
    forced: list[str] = []
    for section, specs in schema.items():
        table = document.get(section)
        if not isinstance(table, dict):
            raise ParameterError(f"{origin}: missing section [{section}]")
        allowed_options = options_schema.get(section, {})
        unknown = sorted(set(table) - set(specs) - set(allowed_options))
        if unknown:
            raise ParameterError(f"{origin}: unknown key(s) {', '.join(f'{section}.{k}' for k in unknown)}")
        for key, spec in specs.items():
            name = f"{section}.{key}"
            if key not in table:
                raise ParameterError(f"{origin}: missing key {name}")
            quantity, was_forced = _parse_entry(name, spec, table[key], origin, force)
            values[name] = quantity
            if was_forced:
                forced.append(name)
        for key, allowed in allowed_options.items():
            name = f"{section}.{key}"
            if key not in table:
                raise ParameterError(f"{origin}: missing key {name}")
            options[name] = _check_option(name, table[key], allowed, origin)
    if schema is SCHEMA:
        _check_relations(values, origin)
    set_name = document.get("name", Path(origin).stem)
    return ParameterSet(str(set_name), values, options, origin, tuple(forced))


def _check_option(name: str, value: object, allowed: tuple[str, ...], origin: str) -> str:
    if value not in allowed:
        raise ParameterError(
            f"{_where(origin, name)} = {value!r} is not allowed; expected one of {', '.join(allowed)}"
        )
    return str(value)


def load(path: str | Path | None = None, *, force: bool = False) -> ParameterSet:
    """Load and validate a parameter set (the bundled default when ``path`` is None)."""
    if path is None:
        ref = resources.files("emulator.model") / "parameter_sets" / f"{DEFAULT_SET}.toml"
        text, origin = ref.read_text(encoding="utf-8"), f"{DEFAULT_SET}.toml"
    else:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ParameterError(f"{path}: cannot read parameter file ({exc.strerror})") from None
        origin = str(path)
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{origin}: not valid TOML: {exc}") from None
    if path is not None and _is_partial(document):
        return _partial(document, origin, force)
    return parse(document, origin, force=force)


def _is_partial(document: Mapping[str, object]) -> bool:
    """A file that names a base set (``extends``) or gives only some sections or keys."""
    if "extends" in document:
        return True
    tables = {sec: document.get(sec) for sec in SCHEMA}
    return any(not isinstance(t, dict) or set(SCHEMA[sec]) - set(t) for sec, t in tables.items())


def _partial(document: Mapping[str, object], origin: str, force: bool) -> ParameterSet:
    """A partial file: its entries override a base set (``extends``, default the bundled one), as
    ``--param`` does. An entry is a table {value, unit[, source]}, a number in the base's unit, or a
    string with its unit ("100 psi")."""
    base_name = document.get("extends", DEFAULT_SET)
    if not isinstance(base_name, str) or not base_name.strip():
        raise ParameterError(f"{origin}: extends must name a parameter set: {DEFAULT_SET} or a file")
    base = load(None if base_name == DEFAULT_SET else Path(origin).parent / base_name, force=force)
    overrides: dict[str, object] = {}
    for section, table in document.items():
        if section in (*_META_KEYS, "extends"):
            continue
        if section not in SCHEMA:
            raise ParameterError(f"{origin}: unknown section [{section}]; expected {', '.join(SCHEMA)}")
        if not isinstance(table, dict):
            raise ParameterError(f"{origin}: [{section}] must be a table of parameters")
        for key, entry in table.items():
            name = f"{section}.{key}"
            if isinstance(entry, dict):
                extra = sorted(set(entry) - {"value", "unit", "source"})
                if "value" not in entry or extra:
                    raise ParameterError(f"{_where(origin, name)} must be a table {{ value, unit, source }}")
                entry = f"{entry['value']} {entry['unit']}" if "unit" in entry else entry["value"]
            overrides[name] = entry
    try:
        params = apply_overrides(base, overrides, force=force, source=origin)
    except ParameterError as exc:
        text = str(exc)
        raise ParameterError(text if text.startswith(origin) else f"{origin}: {text}") from None
    name = document.get("name", f"{base.name}+{Path(origin).stem}")
    return replace(params, name=str(name), origin=f"{origin} over {base.origin}")


def resolve_name(params: ParameterSet, name: str) -> str:
    """``section.key`` for a full name or a key that is unique across sections."""
    if name in params.values or name in params.options:
        return name
    matches = [n for n in (*params.values, *params.options) if n.split(".", 1)[1] == name]
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise ParameterError(f"parameter {name!r} is ambiguous: {', '.join(matches)}")
    raise ParameterError(f"unknown parameter {name!r} (see the parameter file for the names)")


def _parse_override(name: str, value: object, current: Quantity, dimension: str) -> tuple[float, str]:
    """An override value: a number (in the parameter's unit) or a string 'number [unit]'."""
    if isinstance(value, bool):
        raise ParameterError(f"override {name}: expected a number, got {value!r}")
    if isinstance(value, int | float):
        return float(value), current.unit
    if isinstance(value, str):
        parts = value.strip().split(None, 1)
        try:
            number = float(parts[0]) if parts else math.nan
        except ValueError:
            number = math.nan
        if not parts or math.isnan(number):
            raise ParameterError(
                f"override {name}={value!r}: expected a number, optionally with a unit "
                f"(e.g. '{_fmt(current.given)} {current.unit}')"
            )
        unit = parts[1].strip() if len(parts) == 2 else current.unit
        try:
            to_si(number, unit, dimension)
        except UnitError as exc:
            raise ParameterError(f"override {name}: {exc}") from None
        return number, unit
    raise ParameterError(f"override {name}: expected a number, got {value!r}")


def apply_overrides(
    params: ParameterSet,
    overrides: Mapping[str, object],
    *,
    force: bool = False,
    source: str = "override",
    force_hint: str = FORCE_HINT,
) -> ParameterSet:
    """Apply ``{name: value}``; names are ``section.key`` or a unique key.

    Numbers are in the unit the set gives the parameter in; strings may carry
    their own unit (``"7.5 m"``). Options take their string value.
    """
    values = dict(params.values)
    options = dict(params.options)
    forced = set(params.forced)
    for raw_name, value in overrides.items():
        name = resolve_name(params, raw_name)
        section, key = name.split(".", 1)
        if name in options:
            options[name] = _check_option(name, value, OPTIONS[section][key], source)
            continue
        spec = SCHEMA[section][key]
        number, unit = _parse_override(name, value, values[name], spec.dimension)
        si = to_si(number, unit, spec.dimension)
        if _check_bounds(name, spec, si, unit, source, force, force_hint):
            forced.add(name)
        else:
            forced.discard(name)
        values[name] = Quantity(si=si, unit=unit, given=number, source=source)
    _check_relations(values, source)
    return replace(params, values=values, options=options, forced=tuple(sorted(forced)))


def parse_assignments(items: list[str]) -> dict[str, str]:
    """CLI ``--param NAME=VALUE`` strings to a dict; refuses items without '='."""
    result: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise ParameterError(f"--param {item!r}: expected NAME=VALUE, e.g. brake_valve.c1=2700")
        result[name.strip()] = value.strip()
    return result
