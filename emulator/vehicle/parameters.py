"""Vehicle sets and road surfaces: loaded from TOML and validated like the brake's parameter set.

``load_vehicle("truck-4x2-loaded")`` (a bundled set by name) or
``load_vehicle("my_truck.toml")`` (a file); ``road("dry")`` or
``road("dry", "ice")`` (left, right) from the bundled ``surfaces.toml``.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from emulator.model.parameters import ParameterError, ParameterSet, parse
from emulator.vehicle.schema import SURFACE_SCHEMA, VEHICLE_SCHEMA

DEFAULT_VEHICLE = "truck-4x2-loaded"
DEFAULT_SURFACE = "dry"


def vehicle_names() -> list[str]:
    """The bundled vehicle sets."""
    folder = resources.files("emulator.vehicle") / "sets"
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def _read(path_or_text: Path | str, origin: str, *, is_text: bool = False) -> dict:
    try:
        text = path_or_text if is_text else Path(path_or_text).read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"{origin}: cannot read ({exc.strerror})") from None
    try:
        return tomllib.loads(str(text))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{origin}: not valid TOML: {exc}") from None


def load_vehicle(name: str | Path = DEFAULT_VEHICLE, *, force: bool = False) -> ParameterSet:
    """A bundled vehicle set by name, or a vehicle TOML file (docs/model.md, Vehicle)."""
    text = str(name)
    if text in vehicle_names():
        ref = resources.files("emulator.vehicle") / "sets" / f"{text}.toml"
        document, origin = (
            _read(ref.read_text(encoding="utf-8"), f"{text}.toml", is_text=True),
            f"{text}.toml",
        )
    elif text.endswith(".toml") or Path(text).exists():
        document, origin = _read(Path(text), text), text
    else:
        raise ParameterError(
            f"unknown vehicle {text!r}: expected one of {', '.join(vehicle_names())} or a .toml file"
        )
    params = parse(document, origin, force=force, schema=VEHICLE_SCHEMA, options_schema={})
    if not params.si("vehicle.l_f") < params.si("vehicle.L"):
        raise ParameterError(
            f"{origin}: vehicle.l_f must be less than vehicle.L (the centre of gravity "
            "lies between the axles)"
        )
    _check_order(params, origin, "engine", ("n_idle", "n_peak_from", "n_peak_to", "n_fall", "n_governor"))
    _check_order(params, origin, "engine", ("n_launch_0", "n_launch_full"), strict=False)
    _check_order(params, origin, "driveline", ("n_down", "n_up"))
    _check_order(params, origin, "air_supply", ("valve_close", "valve_open", "cut_in", "cut_out"))
    if params.si("driveline.first_gear") != round(params.si("driveline.first_gear")):
        raise ParameterError(f"{origin}: driveline.first_gear must be a whole gear")
    return params


def _check_order(
    params: ParameterSet, origin: str, section: str, keys: tuple[str, ...], strict: bool = True
) -> None:
    """Refuse, by name, a set whose ``section.keys`` do not rise (``strict``), or fall (not)."""
    for a, b in itertools.pairwise(keys):
        va, vb = params.si(f"{section}.{a}"), params.si(f"{section}.{b}")
        if va > vb or (strict and va == vb):
            word = "less than" if strict else "at most"
            raise ParameterError(f"{origin}: {section}.{a} must be {word} {section}.{b}")


@dataclass(frozen=True)
class Surface:
    """One road surface's Burckhardt coefficients (docs/model.md, Tyres [V-7])."""

    name: str
    c1: float
    c2: float
    c3: float


def surfaces() -> dict[str, Surface]:
    """Every bundled surface by name, validated."""
    ref = resources.files("emulator.vehicle") / "surfaces.toml"
    document = _read(ref.read_text(encoding="utf-8"), "surfaces.toml", is_text=True)
    out = {}
    for name, table in document.items():
        if not isinstance(table, dict):
            raise ParameterError(f"surfaces.toml: {name} is not a table")
        fields = {k: v for k, v in table.items() if k != "description"}
        params = parse(
            {"surface": fields}, "surfaces.toml", schema={"surface": SURFACE_SCHEMA}, options_schema={}
        )
        out[name] = Surface(name, params.si("surface.c1"), params.si("surface.c2"), params.si("surface.c3"))
    return out


def surface(name: str) -> Surface:
    """A bundled surface by name; the error names the ones there are."""
    known = surfaces()
    if name not in known:
        raise ParameterError(f"unknown road surface {name!r}: expected one of {', '.join(known)}")
    return known[name]


@dataclass(frozen=True)
class Road:
    """The surface under the left and the right wheels (split-mu when they differ)."""

    left: Surface
    right: Surface

    def per_wheel(self) -> tuple[Surface, Surface, Surface, Surface]:
        """Surfaces under fl, fr, rl, rr."""
        return self.left, self.right, self.left, self.right


def road(left: str = DEFAULT_SURFACE, right: str | None = None) -> Road:
    """The road with ``left`` under both sides, or ``right`` under the right wheels."""
    return Road(surface(left), surface(left if right is None else right))
