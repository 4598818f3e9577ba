name: silent-ecu
description: >
  The emulated ECU goes silent from 2 s to 3 s: none of its frames reach the
  bus, while the model goes on braking. CHAMBER_PRESSURES is at 100 Hz
  before and after and absent in between; the first frames after the silence
  carry the current pressures.
duration_s: 4.0
faults:
  - {id: silent, kind: silent, message: all, start: 2.0, end: 3.0}
demand:
  breakpoints: "0:0,0.5:0,0.55:60"
expect:
  - {id: rate-before, kind: frame_rate, message: CHAMBER_PRESSURES, min_hz: 99, max_hz: 101, during: [0.0, 2.0]}
  - {id: silent-window, kind: frame_rate, message: CHAMBER_PRESSURES, max_hz: 0, during: [2.0, 3.0]}
  - {id: status-silent-too, kind: frame_rate, message: EMULATOR_STATUS, max_hz: 0, during: [2.0, 3.0]}
  - {id: rate-after, kind: frame_rate, message: CHAMBER_PRESSURES, min_hz: 99, max_hz: 101, during: [3.0, 4.0]}
  - {id: model-keeps-braking, kind: within, signals: [pk1_kpa, pk3_kpa], min: 400, during: [2.0, 3.0]}
  - {id: fresh-values-after, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRL, min: 400, during: [3.05, 4.0]}
