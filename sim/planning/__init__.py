"""Target planning: can an instrument lase this lesion while the endoscope sees the spot,
and with which configuration.

- reach: `plan_reach(...)` per instrument: reachable or not, the fractions of the
  target lased and seen, the best configuration (joint values, motor turns);
  reach_record: its JSON document;
- placement: `place_endoscope(...)`, the automatic endoscope pose of an anatomy
  (clearance: the clearance grid and the scope's base from its tip; anatomy_pose: the
  pose written into anatomy.toml).

Imports `coverage` (its sampler, validity and ray stage) and `scene`.
"""
