"""`larynx-sim place`: a search that finds no clean pose says the tightest clearance (exit 2)."""

import numpy as np

from larynx_sim.models.anatomy.surfaces import TriangleMesh
from larynx_sim.models.ct.anatomy_folder import stl_bytes
from larynx_sim.sim.cli.main import main


def _tube(radius: float, length: float = 60e-3, n: int = 32, rows: int = 31) -> TriangleMesh:
    phi = 2 * np.pi * np.arange(n) / n
    z = np.linspace(0.0, length, rows)
    v = np.array([[radius * np.cos(p), radius * np.sin(p), h] for h in z for p in phi])
    f = []
    for r in range(rows - 1):
        for c in range(n):
            a, b, d, e = r * n + c, r * n + (c + 1) % n, (r + 1) * n + c, (r + 1) * n + (c + 1) % n
            f += [[a, b, e], [a, e, d]]
    return TriangleMesh(v, np.array(f))


def test_a_tube_narrower_than_the_scope_has_no_clean_pose(tmp_path, capsys):
    folder = tmp_path / "narrow"
    folder.mkdir()
    (folder / "tissue_cropped.stl").write_bytes(stl_bytes(_tube(2.5e-3)))  # 5 mm: the scope is 5.38 mm
    (folder / "anatomy.toml").write_text('units = "mm"\nentry_point = [0, 0, 50]\ntip_base = [0, 0, 40]\n',
                                         encoding="utf-8")
    assert main(["place", "--anatomy", str(folder), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no endoscope pose is clean" in err and "tightest clearance found is -" in err
    assert "before `larynx-sim place`" not in (folder / "anatomy.toml").read_text(encoding="utf-8")


def test_bad_flags_get_one_line(tmp_path, capsys):
    for argv, match in ((["place", "--anatomy", "phantom-1"], "give --out FILE"),
                        (["place", "--anatomy", "phantom-1", "--out", str(tmp_path / "a.toml"), "--margin-mm", "9"],
                         "--margin-mm"),
                        (["place", "--anatomy", "phantom-1", "--out", str(tmp_path / "a.toml"), "--above-glottis-mm",
                          "40,10"], "--above-glottis-mm"),
                        (["place", "--anatomy", str(tmp_path / "none")], "not an anatomy folder"),
                        (["place", "--anatomy", "phantom-1", "--out", str(tmp_path / "pose.toml")],
                         "must be a file named anatomy.toml"),
                        (["place", "--anatomy", "phantom-1", "--out", str(tmp_path / "anatomy.toml"),
                          "--estimate-configs", "300000"], "the finalists run 4 times the configurations"),
                        (["place", "--anatomy", "phantom-1", "--out", str(tmp_path / "anatomy.toml"), "--workers",
                          "100000"], "one worker per core")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and match in err, err
