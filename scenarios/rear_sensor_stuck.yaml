name: rear-pressure-sensor-stuck
description: >
  The rear-right chamber's pressure sensor sticks at 2 s, during a held
  full application, at the value it then reads. The driver releases at 3 s:
  the model's S4 pressure falls to zero, the sensor (and PressureRR on the
  bus) keeps reading the full pressure until the fault clears at 5 s; the
  other sensors follow the model throughout.
duration_s: 6.0
faults:
  - {id: s4-sensor-stuck, kind: sensor_stuck, sensor: pk4, start: 2.0, end: 5.0}
demand:
  breakpoints: "0:0,0.5:0,0.55:100,3:100,3.05:0"
expect:
  - {id: model-s4-released, kind: within, signal: pk4_kpa, max: 5, during: [4.0, 5.0]}
  - {id: sensor-reads-constant, kind: within, signal: sensor.pk4, min: 770, max: 775, during: [2.0, 4.99]}
  - {id: bus-reads-constant, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRR, min: 770, max: 775, during: [2.0, 4.99]}
  - {id: s3-sensor-follows, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRL, max: 5, during: [4.0, 5.0]}
  - {id: sensor-back-after-clear, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRR, max: 5, during: [5.01, 6.0]}
  - {id: fault-counted-in-status, kind: status, signal: ActiveFaults, equals: 1, during: [2.1, 4.9]}
