"""One clock-free tick carries a frame through the pipeline.

frames in -> [demand seam] -> decoded demand (and EMULATOR_CONTROL) -> plunger
travel -> [parameters seam] -> integrate one frame -> sensor readings ->
[sensors seam] -> frames out -> [frames seam]. The seams are where the active
faults of ``Ecu.faults`` act (:mod:`emulator.faults`). The real-time loop, the offline runners and the tests
all call :func:`tick`; only the loop knows the wall clock. A tick at frame
index n applies the demand received up to now over [t_n, t_n+1) and returns
the frames of the state at t_n+1, which the loop sends at wall time t_n+1.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import can
import cantools

from emulator.bus import dbc, sensors
from emulator.bus.demand import DemandConfig, DemandReceiver, Policy, Reason
from emulator.bus.j1939.name import Name
from emulator.bus.j1939.network import Node, State
from emulator.bus.transmit import Transmitter
from emulator.faults import dtc
from emulator.faults.injector import FaultSet
from emulator.faults.sensor import Indication
from emulator.inputs.profile import plunger_m
from emulator.model.parameters import ParameterSet
from emulator.pipeline.control import ControlConfig, ControlReceiver
from emulator.pipeline.events import EventLog
from emulator.pipeline.j1939_stage import J1939Stage
from emulator.runner.offline import make_integrator
from emulator.solver.integrator import Integrator, SolverError, SolverSettings

REJECT_SATURATION = 250  # J1939: 251-255 are reserved / not available
DEMAND_AGE_NEVER_MS = 65535


@dataclass
class Ecu:
    """Everything that persists between ticks."""

    integrator: Integrator
    demand: DemandReceiver
    tx: Transmitter
    control: ControlReceiver
    faults: FaultSet
    j1939: J1939Stage
    yh_full_m: float
    frame_ms: int
    overruns: int = 0
    solver_errors: int = 0
    active_faults: int = 0
    ignored: int = 0
    last_pedal_pct: float = 0.0
    #: The sensor readings of the last frames sent, after the sensor faults, and the indications sent.
    readings: sensors.Readings = field(default_factory=dict)
    indications: dict[str, Indication] = field(default_factory=dict)
    log: EventLog = field(default_factory=EventLog)

    @property
    def frame(self) -> int:
        return self.integrator.frame_index

    @property
    def t(self) -> float:
        return self.integrator.t

    @property
    def control_enabled(self) -> bool:
        return self.control.config.enabled


def build(
    params: ParameterSet,
    db: cantools.database.can.Database,
    *,
    source_address: int = 0x80,
    demand: DemandConfig | None = None,
    settings: SolverSettings | None = None,
    control: ControlConfig | None = None,
    drained: tuple[str, ...] = (),
    name: Name | None = None,
    claimed: bool = True,
) -> Ecu:
    """An ECU at rest (reservoirs in ``drained`` empty): the model's initial state, no demand yet.

    ``claimed``: the J1939 address is taken as ours (offline: no other node); the real-time loop
    builds with False and claims it on the bus before the first frame.
    """
    tx = Transmitter(db, source_address)
    node = Node(name or Name(), source_address, state=State.NORMAL if claimed else State.CLAIMING)
    integrator = make_integrator(params, frame_s=tx.period_ms / 1e3, settings=settings, drained=drained)
    receiver = DemandReceiver(db, demand or DemandConfig(), tx.period_ms)
    faults = FaultSet(integrator.coefficients.copy())
    ctl = ControlReceiver(db, control or ControlConfig())
    stage = J1939Stage(node, tx.period_ms, int(dbc.message(db, "DM1").cycle_time))
    return Ecu(integrator, receiver, tx, ctl, faults, stage, params.si("input.yh_full"), tx.period_ms)


def _saturate(n: int) -> int:
    return min(n, REJECT_SATURATION)


def _status(ecu: Ecu, name: str) -> dict[str, float]:
    n = ecu.frame
    if name == "EMULATOR_STATUS":
        age = ecu.demand.age_frames(n)
        age_ms = DEMAND_AGE_NEVER_MS if age is None else min(age * ecu.frame_ms, DEMAND_AGE_NEVER_MS)
        return {
            "DemandState": int(ecu.demand.state(n)),
            "TimeoutPolicy": 1 if ecu.demand.config.policy is Policy.HOLD else 0,
            "ControlEnabled": 1 if ecu.control_enabled else 0,
            "ActiveFaults": min(ecu.active_faults, 15),
            "Overruns": _saturate(ecu.overruns),
            "SimTime": ecu.integrator.t,
            "DemandAge": age_ms,
        }
    if name == "EMULATOR_E2E":
        m = ecu.demand.machine
        return {
            "DemandLost": m.lost,
            "DemandSyncFrames": ecu.demand.syncing,
            "DemandSyncLosses": m.sync_losses,
            "DemandTimeouts": m.timeouts,
            "ControlRepeated": ecu.control.repeated,
        }
    r = ecu.demand.rejected
    return {
        "RejectedDlc": _saturate(r[Reason.DLC]),
        "RejectedCrc": _saturate(r[Reason.CRC]),
        "RejectedRepeated": _saturate(r[Reason.REPEATED]),
        "RejectedJumped": _saturate(r[Reason.JUMPED]),
        "RejectedRange": _saturate(r[Reason.RANGE]),
        "RejectedSender": _saturate(r[Reason.SENDER]),
        "ControlAccepted": _saturate(ecu.control.accepted),
        "ControlRefused": _saturate(ecu.control.refused),
    }


def frames_now(ecu: Ecu) -> list[can.Message]:
    """The frames due at the current frame index, for the current state, after the active faults."""
    t = ecu.t
    readings, shown = ecu.faults.sensors(sensors.read(ecu.integrator.y, ecu.integrator.coefficients), t)
    ecu.readings, ecu.indications = readings, shown
    ecu.active_faults = ecu.faults.count(t)
    dtcs = [dtc.of(f) for f in ecu.faults.active(t)] if ecu.faults.faults else ()
    status = lambda name: _status(ecu, name)  # noqa: E731
    network = ecu.j1939.outgoing(ecu.frame, dtcs, ecu.tx, readings, status, shown)
    if ecu.j1939.node.silent:
        return network  # the address is lost: a Cannot Claim, and then nothing
    frames = network + ecu.tx.frames(ecu.frame, ecu.frame_ms, readings, status, shown)
    return ecu.faults.outgoing(frames, ecu.frame, t)


def tick(ecu: Ecu, rx: Iterable[can.Message]) -> list[can.Message]:
    """Take the frames received since the last tick, integrate one frame, return the frames to send."""
    n, t = ecu.frame, ecu.t
    if ecu.faults.faults:
        rx = ecu.faults.incoming(list(rx), n, t)
    for msg in rx:  # the caller bounds how many (the real-time loop's drain)
        if ecu.demand.handles(msg):
            ecu.demand.receive(msg, n)
        elif ecu.control.handles(msg):
            ecu.control.receive(msg, n, ecu.faults, t, ecu.log)
        elif ecu.j1939.handles(msg):
            for line in ecu.j1939.receive(msg):
                ecu.log.append(f"t={t:.2f} s: {line}")
        else:
            ecu.ignored += 1
    c = ecu.faults.coefficients(t)
    if c is not None:  # the pneumatic faults changed: the model from this frame on
        ecu.integrator.coefficients[:] = c
    pedal = ecu.demand.pedal_pct(n)
    ecu.last_pedal_pct = pedal
    try:
        ecu.integrator.advance(plunger_m(pedal, ecu.yh_full_m))
    except SolverError as exc:  # keep the loop and simulated time going; the state stays where it got
        ecu.solver_errors += 1
        ecu.integrator.frame_index += 1
        ecu.log.append(str(exc))
    return frames_now(ecu)
