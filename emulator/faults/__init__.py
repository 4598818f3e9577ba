"""Fault injection: each fault a small object hooked at a named seam of the pipeline.

Seams (see :mod:`emulator.pipeline.tick`): demand (frames received),
parameters (the model's coefficients), sensors (readings), frames (frames
sent). Nothing here reaches into the solver. :mod:`.catalogue` lists every
kind; :mod:`.injector` applies the active ones.
"""
