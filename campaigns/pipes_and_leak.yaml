name: pipes-and-leak
description: >
  The brake-timing scenarios (FMVSS 121 actuation and release, R13 response
  time) with the long pipes at 5, 7.5 and 10 m, healthy and with a 2 mm leak
  in the front-left chamber from the start: 3 scenarios x 3 x 2 = 18 cases.
  Every timing requirement holds in every case. The leak costs the front axle
  part of its pressure: R13's asymptote check fails with it at every length,
  and with 10 m pipes the release test no longer starts from 95 psi.
scenarios:
  - ../scenarios/fmvss121_actuation.yaml
  - ../scenarios/fmvss121_release.yaml
  - ../scenarios/r13_response_time.yaml
matrix:
  parameters:
    long_pipe_m: [5, 7.5, 10]
  faults:
    - none
    - {id: leak-fl, kind: leak, at: pk1, diameter_mm: 2}
