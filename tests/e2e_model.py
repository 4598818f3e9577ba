"""An independent model of the E2E state machine, written from the rules as the README and
docs/bus.md state them, as a pure function of the whole history. It never looks at the
implementation's state."""

from __future__ import annotations

from emulator.bus.e2e_state import E2EConfig

#: An event that asks "is data in use at this frame?" instead of bringing a frame.
QUERY = "query"


def model_used(events, cfg: E2EConfig) -> list[bool]:
    """For each event (frame index, counter, None for a failed frame, or QUERY): is its data used
    (for QUERY: is the last good data in use at that frame)?"""
    out = []
    valid = False
    ref = None
    run = 0
    last_used = last_seq = None
    window: list[bool] = []
    timeout = cfg.timeout_frames
    for frame, counter in events:
        if valid and timeout is not None and frame - last_used > timeout:
            valid, run = False, 0
        if not valid and run and timeout is not None and frame - last_seq > timeout:
            run = 0
        if counter is QUERY:
            out.append(valid)
            continue
        used = False
        if counter is None or (ref is not None and (counter - ref) % 16 == 0):
            if valid:
                window = [*window, True][-cfg.window :]
                if window.count(True) > cfg.max_errors:
                    valid, run = False, 0
            else:
                run = 0
        elif ref is None or (counter - ref) % 16 > cfg.max_delta:
            valid, ref, run, last_seq = False, counter, 0, frame
            if run >= cfg.resync:
                valid, used, last_used, window = True, True, frame, []
        else:
            ref, last_seq = counter, frame
            if valid:
                window = [*window, False][-cfg.window :]
                used, last_used = True, frame
            else:
                run += 1
                if run >= cfg.resync:
                    valid, used, last_used, window = True, True, frame, []
        out.append(used)
    return out
