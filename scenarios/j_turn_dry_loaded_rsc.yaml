name: j-turn-dry-loaded-rsc
description: >
  An FMVSS 136-style J-turn, loaded, dry: entered coasting at 60 km/h, the
  steering wheel turned in 0.3 s to the 137 deg that hold a 45.7 m (150 ft)
  circle at the entry speed (L / R + K a_y), and held. Without roll-over
  control the rear inner wheel lifts (at 0.49 g: t_r / (2 h_y) g), and then
  the front inner one: the truck rolls over (j_turn_dry_loaded_no_rsc.yaml).
  With the reference RSC, which brakes every wheel from the rise of the
  lateral acceleration (a_y + 0.5 s da_y/dt above 0.8 of the roll-over
  threshold), no wheel lifts. FMVSS 136 itself judges the speed reduction;
  its figure is the trace's (v_kmh).
duration_s: 6.0
vehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 60}
valves: {abs: reference, esc: reference}
steer: "0:0,1:0,1.3:137"
demand:
  breakpoints: "0:0"
expect:
  - {id: no-wheel-lifts, kind: wheel_lift, lifts: false}
