name: corrupted-crcs-ignored
description: >
  From 2 s to 3.5 s every BRAKE_DEMAND frame arrives with a wrong CRC, while
  the tester releases the pedal at 2.5 s. The ECU rejects them all (counted in
  EMULATOR_REJECTS), so the release is not taken: with the hold policy the
  chambers keep the last valid demand (full) until valid frames return at 3.5 s.
duration_s: 5.0
faults:
  - {id: bad-crc, kind: corrupt_crc, message: BRAKE_DEMAND, start: 2.0, end: 3.5}
demand:
  policy: hold
  breakpoints: "0:0,0.5:0,0.55:100,2.5:100,2.55:0"
expect:
  - {id: release-ignored, kind: within, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], min: 700, during: [2.0, 3.5]}
  - {id: crc-rejections-counted, kind: status, signal: RejectedCrc, min: 100, at: 3.5}
  - {id: timeout-while-rejected, kind: status, signal: DemandState, equals: 2, during: [2.3, 3.5]}
  - {id: released-after, kind: reaches, signals: [pk1_kpa, pk2_kpa, pk3_kpa, pk4_kpa], value: 34.5, direction: falling, after: fault_end:bad-crc, within: 0.6}
