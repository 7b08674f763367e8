"""What target planning is asked: the target on the scored surface and the planner's knobs.

- reach_target: `target_from_point`, `target_from_region`, `target_from_file`;
- reach_params: `ReachParams` and the planner's constants.

Imports `anatomy`, `files` and the foundation modules.
"""
