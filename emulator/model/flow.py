"""Flow through throttles: eq. (45) and the throttle coefficient psi (docs/model.md, Flow)."""

from __future__ import annotations

import math

from emulator.kernel import kernel


@kernel
def g(p: float, pj: float, shape: float) -> float:
    """Modified Myatlyuk-Avtushko flow function, eq. (45) [Pa].

    ``p``, ``pj``: absolute pressures upstream and downstream [Pa];
    ``shape``: the constant 1.13 of eq. (45) [-]. Positive when air flows
    from ``p`` to ``pj``; antisymmetric, continuous, slope 1/(shape - 1) at
    ``p == pj``; ``g(p, 0) = p / shape`` (choked flow).
    """
    if p == pj:
        return 0.0
    if p > pj:
        return p * (p - pj) / (shape * p - pj)
    return pj * (p - pj) / (shape * pj - p)


@kernel
def dg(p: float, pj: float, shape: float) -> tuple[float, float]:
    """Partial derivatives (dg/dp, dg/dpj) of eq. (45) [-].

    For p >= pj, with d = shape p - pj: dg/dp = ((2p - pj) d - shape p (p - pj)) / d^2 and
    dg/dpj = -(shape - 1) p^2 / d^2; for p < pj the mirror image (g is antisymmetric).
    Both are continuous at p == pj, where they are +-1/(shape - 1).
    """
    if p >= pj:
        d = shape * p - pj
        return ((2.0 * p - pj) * d - shape * p * (p - pj)) / (d * d), -(shape - 1.0) * p * p / (d * d)
    d = shape * pj - p
    return (shape - 1.0) * pj * pj / (d * d), -((2.0 * pj - p) * d - shape * pj * (pj - p)) / (d * d)


def psi(f_e: float, kappa: float, r_gas: float, temperature: float, choke: float) -> float:
    """Throttle coefficient psi = choke * f_e * sqrt(kappa R T) [m^3/s] (docs/model.md, Flow).

    ``f_e``: effective cross-section [m^2]; ``kappa`` [-]; ``r_gas`` [J/(kg K)];
    ``temperature`` [K]; ``choke``: 0.654 [-]. With psi, a chamber of volume V
    obeys dp/dt = (psi / V) * g.
    """
    return choke * f_e * math.sqrt(kappa * r_gas * temperature)


def circle_area(d: float) -> float:
    """pi d^2 / 4 [m^2] for a diameter ``d`` [m]."""
    return math.pi * d * d / 4.0


def pipe_flow_coefficient(length: float, bore: float, friction: float) -> float:
    """mu_pipe(L) = 1 / sqrt(1 + lambda L / d) [-], assumption [A-1]."""
    return 1.0 / math.sqrt(1.0 + friction * length / bore)


def segment_flow_coefficient(length: float, bore: float, friction: float) -> float:
    """mu_seg = min(1, 2 mu_pipe(L)) [-] of each of a long pipe's 4 throttles [A-1].

    Four equal throttles in series pass about what one with mu / sqrt(4) does.
    """
    return min(1.0, 2.0 * pipe_flow_coefficient(length, bore, friction))


def long_pipe_chamber_volume(length: float, bore: float) -> float:
    """V_l = pi d^2 L / 12 [m^3]: each of 3 internal chambers holds a third [A-2]."""
    return circle_area(bore) * length / 3.0
