"""The status stage: the values of the emulator's own status messages, from the stages' counters.

It reads the receivers' state and the frame context, and writes
``frame.status`` by signal name, in the frames that send a status message
or answer a request; the transmitter encodes them as the DBC says
(scaling, and clamping to the signal's range: the counts saturate there).
"""

from __future__ import annotations

from dataclasses import dataclass

import cantools

from emulator.bus import dbc
from emulator.bus.commands import WHEELS, BusCommands, electronic
from emulator.bus.demand import DemandReceiver, Policy, Reason
from emulator.bus.j1939.stage import J1939Stage
from emulator.bus.protected import ProtectedReceiver
from emulator.bus.transmit import STATUS_MESSAGES, Transmitter
from emulator.bus.valve_inputs import ValveSource
from emulator.faults.control import ControlReceiver
from emulator.pipeline.context import Frame

#: EMULATOR_REJECTS' signal of each rejection reason.
REJECT_SIGNALS: dict[Reason, str] = {
    Reason.DLC: "RejectedDlc",
    Reason.CRC: "RejectedCrc",
    Reason.REPEATED: "RejectedRepeated",
    Reason.JUMPED: "RejectedJumped",
    Reason.RANGE: "RejectedRange",
    Reason.SENDER: "RejectedSender",
}


@dataclass
class StatusStage:
    demand: DemandReceiver
    control: ControlReceiver
    commands: BusCommands
    db: cantools.database.can.Database
    frame_ms: int
    #: Read only: which messages are due, and whether a request may ask for one.
    tx: Transmitter
    network: J1939Stage
    #: Where the modulators' inputs come from (the receive stage's: ``commands``, or an offline source).
    valves: ValveSource

    def __post_init__(self) -> None:
        age = dbc.message(self.db, "EMULATOR_STATUS").get_signal_by_name("DemandAge")
        self._age_never = float(age.maximum)  # "never, or longer than the field holds"

    def run(self, frame: Frame) -> None:
        if not self.network.has_requests and not any(n in STATUS_MESSAGES for n in self.tx.due(frame.n)):
            return  # nothing will send them this frame (half the frames, with the bundled DBC)
        d, c, m = self.demand, self.control, self.demand.machine
        n = frame.n
        age = d.age_frames(n)
        status = {
            "DemandState": int(d.state(n)),
            "TimeoutPolicy": 1 if d.config.policy is Policy.HOLD else 0,
            "ControlEnabled": 1 if c.config.enabled else 0,
            "ActiveFaults": frame.active_faults,
            "Overruns": frame.overruns,
            "SimTime": frame.t_s,
            "DemandAge": self._age_never if age is None else min(age * self.frame_ms, self._age_never),
            "ControlAccepted": c.accepted,
            "ControlRefused": c.refused,
            "DemandLost": m.lost,
            "DemandSyncFrames": d.syncing,
            "DemandSyncLosses": m.sync_losses,
            "DemandTimeouts": m.timeouts,
            "ControlRepeated": c.repeated,
        }
        for reason, signal in REJECT_SIGNALS.items():
            status[signal] = d.rejected[reason]
        cmd = self.commands
        status["ValveCommandState"] = int(cmd.valves.state(n))
        status["PressureDemandState"] = int(cmd.pressure.state(n))
        # The wheels under electronic control over frame n, the frame the states above describe (not
        # frame.valves, those of the frame just computed: at a timeout the two said opposite things).
        for wheel, on in zip(WHEELS, electronic(*self.valves.at(n)), strict=True):
            status[f"Electronic{wheel}"] = int(on)
        _stream_counts(status, "Valves", cmd.valves)
        _stream_counts(status, "Pressure", cmd.pressure)
        frame.status = status


def _stream_counts(status: dict[str, float], prefix: str, stream: ProtectedReceiver) -> None:
    """EMULATOR_REJECTS_VALVES' or _PRESSURE's signals of ``stream``."""
    for reason, signal in REJECT_SIGNALS.items():
        status[prefix + signal] = stream.rejected[reason]
    status[prefix + "Timeouts"] = stream.machine.timeouts
    status[prefix + "SyncLosses"] = stream.machine.sync_losses
