"""What a parameter set must contain: every parameter's dimension and bounds.

The values themselves live in data files (``parameter_sets/*.toml``); this
module only says what is allowed. Bounds are in SI. A *hard* bound can never
be crossed; a *soft* bound (the paper's 5-10 m range of the long pipes) can
be crossed only when the caller forces it.
"""

from __future__ import annotations

from dataclasses import dataclass

INF = float("inf")


@dataclass(frozen=True)
class Spec:
    """Dimension, bounds (SI) and meaning of one parameter."""

    dimension: str
    low: float
    high: float
    meaning: str
    low_inclusive: bool = False
    soft_low: float | None = None
    soft_high: float | None = None


def _positive(dimension: str, meaning: str, high: float = INF) -> Spec:
    return Spec(dimension, 0.0, high, meaning)


def _long_pipe(meaning: str) -> Spec:
    return Spec("length", 0.0, 100.0, meaning, soft_low=5.0, soft_high=10.0)


MM = 1e-3
#: section -> key -> Spec. The order is the order of docs/model.md, Parameters.
SCHEMA: dict[str, dict[str, Spec]] = {
    "air": {
        "kappa": Spec("1", 1.0, 2.0, "adiabatic index"),
        "R": _positive("gas_constant", "gas constant of air"),
        "T": Spec("temperature", 200.0, 400.0, "air temperature (isothermal)"),
        "p_a": Spec("pressure", 50e3, 120e3, "atmospheric pressure, absolute"),
    },
    "flow": {
        "choke_coefficient": _positive("1", "factor of the throttle coefficient psi", 1.0),
        "shape": Spec("1", 1.0, 2.0, "shape constant of the flow function, eq. (45)"),
    },
    "supply": {
        "p_s": Spec("pressure", 0.0, 1.2e6, "supply pressure of Z1-Z3, gauge", low_inclusive=True),
    },
    "containers": {
        "V_z1": _positive("volume", "reservoir Z1 (circuit I, section 1 / rear control)"),
        "V_z2": _positive("volume", "reservoir Z2 (circuit II, section 2 / front)"),
        "V_z3": _positive("volume", "reservoir Z3 (relay valve supply)"),
    },
    "pipes": {
        "bore": _positive("length", "inner diameter of all pipes", 0.1),
        "lambda": _positive("1", "friction factor of the pipe flow coefficient [A-1]", 1.0),
        "pipe5_length": _long_pipe("long pipe 5, Z1 -> brake valve section 1"),
        "pipe6_length": _long_pipe("long pipe 6, Z2 -> brake valve section 2"),
        "pipe8_length": _long_pipe("long pipe 8, section 1 -> relay control chamber"),
        "pipe9_length": _long_pipe("long pipe 9, section 2 -> tee"),
        "pipe10_length": _positive("length", "short pipe 10, tee -> S1", 5.0),
        "pipe14_length": _positive("length", "short pipe 14, tee -> S2", 5.0),
        "pipe18_length": _positive("length", "short pipe 18, Z3 -> relay supply", 5.0),
        "pipe20_length": _positive("length", "short pipe 20, relay -> S3", 5.0),
        "pipe21_length": _positive("length", "short pipe 21, relay -> S4", 5.0),
        "tee_volume": _positive("volume", "volume of the tee w [A-11]"),
    },
    "brake_valve": {
        **{k: _positive("volume", f"brake valve chamber {k}") for k in ("V11", "V12", "V13", "V21", "V22")},
        **{k: _positive("stiffness", f"brake valve spring {k}") for k in ("ch", "c1", "c2", "c3", "c4")},
        **{
            k: Spec("force", 0.0, 1e4, f"spring preload {k}", low_inclusive=True)
            for k in ("F10", "F20", "F30", "F40")
        },
        **{k: _positive("length", f"piston / poppet diameter {k}", 0.5) for k in ("D1", "D2", "D3", "D4")},
        "a1": _positive("length", "clearance of section 1", 10 * MM),
        "a2": _positive("length", "clearance of section 2", 10 * MM),
        "a3": Spec("length", 0.0, 10 * MM, "push-through clearance", low_inclusive=True),
        "q1": _positive("length", "max. displacement of piston 1 (> a1)", 20 * MM),
        "q2": _positive("length", "max. displacement of piston 2 (> a2)", 20 * MM),
        **{k: _positive("length", f"channel diameter {k}", 0.1) for k in ("d1d", "d1o", "d13", "d2d", "d2o")},
    },
    "relay_valve": {
        "V1": _positive("volume", "relay supply chamber"),
        "V2": _positive("volume", "relay output chamber"),
        "V4": _positive("volume", "relay control chamber"),
        "D": _positive("length", "relay piston diameter", 0.5),
        "yr_max": _positive("length", "relay piston max. displacement", 20 * MM),
        "cr": _positive("stiffness", "relay spring"),
        "d_r": _positive("length", "diameter of f_rmax [A-6]", 0.1),
    },
    "brake_chambers": {
        "D1j": _positive("length", "membrane, bigger diameter", 0.5),
        "D2j": _positive("length", "membrane, smaller diameter", 0.5),
        "s": _positive("length", "max. rod stroke", 0.2),
        "V0": _positive("volume", "initial chamber volume"),
        "c": Spec("stiffness", 0.0, INF, "return spring", low_inclusive=True),
        "c_p": _positive("stiffness", "stiffness of the covers"),
        "b_p": _positive("damping", "damping of the covers"),
        "m": _positive("mass", "reduced mass of the rod"),
        "P": Spec("force", -1e5, 1e5, "constant force on the rod", low_inclusive=True),
    },
    "input": {
        "yh_full": _positive("length", "plunger travel at 100 % pedal [A-12]", 50 * MM),
    },
}

#: Options: section -> key -> allowed string values.
OPTIONS: dict[str, dict[str, tuple[str, ...]]] = {
    "relay_valve": {"exhaust": ("proportional", "switching")},
}
