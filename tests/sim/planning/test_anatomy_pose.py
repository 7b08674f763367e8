import tomllib

import pytest

from larynx_sim.sim.planning.anatomy_pose import rewrite_pose
from tests.paths import SCANS

TEXT = """# a larynx
units = "mm"

# the lab's pose
entry_point = [17.27, 20.6,
               44.56]
tip_base = [17.55, 20.7, 40.92]
initial_configuration = [0, 0.5, 0, 0, 0, 0]

[airway]
superior = [0.0, 0.0, 1.0]

[placement]
method = "old"
"""


def test_the_old_pose_is_commented_and_the_new_one_read():
    new = rewrite_pose(TEXT, [1, 2, 3], [1, 2, 2], [10.0, 0.25, 0, 0, 0, 0], {"method": "new", "tilt_deg": 5.0},
                       "before place:")
    table = tomllib.loads(new)
    assert table["entry_point"] == [1.0, 2.0, 3.0] and table["initial_configuration"][:2] == [10.0, 0.25]
    assert table["placement"] == {"method": "new", "tilt_deg": 5.0} and table["airway"]["superior"][2] == 1.0
    assert "# entry_point = [17.27, 20.6,\n#                44.56]" in new and "# before place:" in new
    assert new.count("[placement]") == 1


@pytest.mark.skipif(not (SCANS / "larynx5_c2").is_dir(), reason="needs ../shared/data/larynx")
def test_a_shared_anatomy_toml_keeps_its_comments():
    text = (SCANS / "larynx5_c2" / "anatomy.toml").read_text(encoding="utf-8")
    new = rewrite_pose(text, [0, 0, 0], [0, 0, -1], [0] * 6, {"method": "x"}, "before:")
    assert all(line in new for line in text.splitlines() if line.startswith("#"))
    assert tomllib.loads(new)["tip_base"] == [0.0, 0.0, -1.0]
