"""Target planning: can an instrument lase this lesion while the endoscope sees the spot,
and with which configuration.

- reach: `plan_reach(...)` per instrument: reachable or not, the fractions of the
  target lased and seen, the best configuration (joint values, motor turns).

Imports `coverage` (its sampler, validity and ray stage) and `scene`.
"""
