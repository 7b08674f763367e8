"""Default output folder names (writing them: tests/models/files/test_atomic_files.py)."""

import re

from larynx_sim.sim.cli.options import default_output


def test_default_name_has_the_kind_and_a_timestamp():
    path = default_output("calibration")
    assert path.parent.name == "results" and re.fullmatch(r"calibration-\d{8}-\d{6}", path.name)


def test_default_name_without_a_kind_is_the_timestamp():
    path = default_output()
    assert path.parent.name == "results" and re.fullmatch(r"\d{8}-\d{6}", path.name)


def test_the_module_no_longer_writes():
    import larynx_sim.sim.cli.options as module

    assert not hasattr(module, "staged_output") and not hasattr(module, "check_output")
