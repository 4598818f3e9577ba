name: stop-fmvss121-60mph
description: >
  FMVSS 121 S5.3.1, service brake stopping distance of a loaded single-unit
  truck from 60 mph (96.56 km/h): within 310 ft (94.5 m), on a dry road.
duration_s: 10.0
vehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 96.56064}
demand:
  breakpoints: "0:0,0.1:0,0.1:100"
expect:
  - {id: stopping-distance, kind: stops_within, max: "310 ft"}
