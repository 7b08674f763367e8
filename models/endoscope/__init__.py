"""The flexible laryngoscope, its working channel and what comes out of it.

- endoscope_spec: `EndoscopeDesign` (Pentax VNL-1570STK) and its MjSpec builder;
- endoscope_kinematics: the scope's analytic kinematics, as the lab framework computes it;
- configuration_space: the six components of a configuration q, by name and unit;
- instrument_mount: the carriage that advances and rolls an instrument in the channel;
- instrument_choice: `parse_instrument` ("steerable", "traditional", "angled:DEG");
- tracked_poses: tracked tip and camera poses of the phantom experiment (CSV).

Imports `files` and the foundation modules.
"""
