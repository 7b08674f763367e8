"""The study file (models.study): grid and explicit designs, anatomies, bounds, messages."""

from pathlib import Path
import re
import warnings

import pytest

from larynx_sim.models.errors import InputFileError, ParameterError
from larynx_sim.models.run_limits import LIMITS, STUDY_RUNS
from larynx_sim.models.sheath.design import LAB_DESIGN, Design
from larynx_sim.models.study import FIBERS, apply_design_keys, design_keys, load_study, study_from_toml
from tests.paths import ROOT, SCANS

EXAMPLE = ROOT / "examples" / "notch-study.toml"

GRID = """\
[study]
anatomies = ["phantom-1"]
fibers = ["steerable"]
[grid]
"sheath.n_notches" = [8, 12]
"sheath.notch_height_mm" = [0.15, 0.19, 0.23]
"""


def _study(text: str, **kwargs):
    return study_from_toml(text, "s.toml", **kwargs)


def _fake_shared(root: Path, ids) -> Path:
    """A shared data folder with an anatomy.toml in each of `ids` (enough for parsing)."""
    for name in ids:
        (root / name).mkdir(parents=True)
        (root / name / "anatomy.toml").write_text('units = "mm"\n', encoding="utf-8")
    return root


def test_a_grid_of_2_x_3_gives_6_designs_in_si():
    study = _study(GRID)
    assert len(study.designs) == 6 and study.swept_keys == ("sheath.n_notches", "sheath.notch_height_mm")
    expected = [(n, h * 1e-3) for n in (8, 12) for h in (0.15, 0.19, 0.23)]
    assert [p.design.sheath.n_notches for p in study.designs] == [n for n, _ in expected]
    assert [p.design.sheath.notch_height for p in study.designs] == pytest.approx([h for _, h in expected],
                                                                                 rel=1e-12)
    first = study.designs[0]
    assert first.label == "n_notches=8, notch_height_mm=0.15"
    assert first.swept == {"sheath.n_notches": 8, "sheath.notch_height_mm": 0.15}
    # keys not swept keep the paper protocol's base design, the lab's model of the prototype
    assert first.design.sheath.notch_width == pytest.approx(LAB_DESIGN.sheath.notch_width, rel=1e-12)
    assert study.base == LAB_DESIGN and study.n_jobs == 6
    assert [p.label for p in _study(GRID).designs] == [p.label for p in study.designs]  # stable


def test_dotted_keys_and_sub_tables_are_the_same_keys():
    quoted = _study(GRID)
    dotted = _study(GRID.replace('"sheath.n_notches"', "sheath.n_notches").replace(
        '"sheath.notch_height_mm"', "sheath.notch_height_mm"))
    table = _study(GRID.replace("[grid]\n", "[grid.sheath]\n").replace('"sheath.', '"'))
    assert [p.design for p in dotted.designs] == [p.design for p in quoted.designs]
    assert [p.label for p in table.designs] == [p.label for p in quoted.designs]


def test_explicit_designs_come_after_the_grid_and_repeats_are_dropped():
    text = GRID + """
[[design]]
label = "long"
[design.sheath]
n_notches = 14
notch_spacing_mm = 1.5

[[design]]
label = "same as a grid point"
[design.sheath]
n_notches = 12
notch_height_mm = 0.19
"""
    study = _study(text)
    assert len(study.designs) == 7 and study.designs[-1].label == "long"
    long = study.designs[-1]
    assert long.design.sheath.n_notches == 14 and long.design.sheath.notch_spacing == pytest.approx(1.5e-3)
    assert long.swept == {"sheath.n_notches": 14, "sheath.notch_height_mm": pytest.approx(0.19)}
    assert "same as a grid point" not in [p.label for p in study.designs]


def test_no_designs_means_the_paper_design_alone():
    paper = _study("[study]\nanatomies = ['phantom-1']\n")
    assert [(p.label, p.design) for p in paper.designs] == [("paper", LAB_DESIGN)]
    strict = _study("[study]\nprotocol = 'strict'\n")
    assert strict.designs[0].design == Design() and strict.base == Design()
    assert strict.anatomies == ("phantom-1", "phantom-2") and strict.fibers == FIBERS and strict.seeds == (1,)


def test_study_settings_are_read():
    study = _study("""\
[study]
name = "n1"
configs = 2000
rays = 500
seeds = 3
fibers = ["steerable", "traditional"]
target_regions = ["ventricles", "vocal_folds_inferior"]
[search]
"sheath.n_notches" = { low = 6, high = 14 }
"sheath.notch_height_mm" = { low = 0.10, high = 0.30, log = true }
""")
    assert (study.name, study.configs, study.rays, study.seeds) == ("n1", 2000, 500, (1, 2, 3))
    assert study.fibers == ("steerable", "traditional")
    assert study.target_regions == ("ventricles", "vocal_folds_inferior")
    assert study.search == {"sheath.n_notches": (6, 14, 1, False), "sheath.notch_height_mm": (0.1, 0.3, None, True)}
    assert _study("[study]\nseeds = [4, 9]\n").seeds == (4, 9)


def test_apply_design_keys_uses_the_design_files_units():
    design = apply_design_keys(Design(), {"sheath.notch_height_mm": 0.2, "sheath.precurvature_deg": 5}, "here")
    assert design.sheath.notch_height == pytest.approx(0.2e-3) and design.sheath.precurvature == pytest.approx(
        0.0872664626, rel=1e-9)
    assert "fiber.beam_divergence_deg" in design_keys() and design_keys()["sheath.n_notches"] is True
    with pytest.raises(ParameterError,
                       match=r"^here: sheath.notch_height_mm = -0.1 is not allowed: must be in \[0.02, 2\] mm"):
        apply_design_keys(Design(), {"sheath.notch_height_mm": -0.1}, "here")


def test_all_shared_expands_to_every_anatomy_folder_sorted(tmp_path):
    root = _fake_shared(tmp_path / "larynx", ["b_scan", "A_scan", "c_scan"])
    (root / "not_an_anatomy").mkdir()
    study = _study("[study]\nanatomies = ['phantom-1', 'all-shared', 'b_scan']\n", shared_root=root)
    assert study.anatomies == ("phantom-1", *(str((root / n).resolve()) for n in ("A_scan", "b_scan", "c_scan")))


def test_all_shared_expands_the_real_shared_scans():
    if not SCANS.is_dir():
        pytest.skip("shared scans not available (../shared/data/larynx)")
    study = _study("[study]\nanatomies = ['all-shared']\n", shared_root=SCANS)
    expected = sorted(p for p in SCANS.iterdir() if (p / "anatomy.toml").is_file())
    assert study.anatomies == tuple(str(p.resolve()) for p in expected) and len(expected) >= 1


def test_anatomy_folders_are_relative_to_the_study_file(tmp_path):
    _fake_shared(tmp_path, ["scans/mine"])
    path = tmp_path / "studies" / "s.toml"
    path.parent.mkdir()
    path.write_text("[study]\nanatomies = ['../scans/mine']\n", encoding="utf-8")
    study = load_study(path)
    assert study.anatomies == (str((tmp_path / "scans" / "mine").resolve()),)
    assert study.name == "s" and study_from_toml("").name == "study"  # default: the file's name


BAD = [
    ("[foo]\nx = 1\n", "'foo'"),
    ("[study]\nconfig = 5\n", "'config'"),
    ('[grid]\n"sheath.n_notches" = []\n', "sheath.n_notches = []"),
    ('[grid]\n"sheath.n_notch" = [8]\n', "'sheath.n_notch' is not a design key"),
    ('[grid]\n"notch_height_mm" = [0.1]\n', "'notch_height_mm' is not a design key"),
    ('[grid]\n"sheath.notch_height_mm" = [0.19, -0.15]\n', "sheath.notch_height_mm = -0.15 is not allowed"),
    ('[grid]\n"sheath.n_notches" = [8, 8.5]\n', "sheath.n_notches = 8.5 is not allowed"),
    ('[grid]\n"sheath.n_notches" = ["8"]\n', "sheath.n_notches = '8' is not allowed"),
    ('[grid]\n"sheath.n_notches" = [8, 8]\n', "sheath.n_notches lists 8 twice"),
    ('[grid]\n"sheath.n_notches" = 8\n', "sheath.n_notches = 8 is not allowed: must be a non-empty list"),
    ("[grid]\n", "[grid] has no keys"),
    ("[[design]]\nn_notches = 8\n", "unknown key 'n_notches'"),
    ("[[design]]\n[design.sheath]\nnotch_hight_mm = 0.2\n", "'sheath.notch_hight_mm' is not a design key"),
    ("[[design]]\n[design.sheath]\nnotch_height_mm = 0\n", "sheath.notch_height_mm = 0 is not allowed"),
    ("[design]\nlabel = 'x'\n", "write [[design]], not [design]"),
    ("[[design]]\nlabel = 'a'\n[[design]]\nlabel = 'a'\n", "label 'a' is used twice"),
    ("[[design]]\nlabel = ''\n", "label = ''"),
    ("[study]\nprotocol = 'lab'\n", "protocol = 'lab'"),
    ("[study]\nconfigs = 0\n", "configs = 0 is not allowed: must be an integer in [1, 1000000]"),
    (f"[study]\nconfigs = {LIMITS['configs'] + 1}\n", "configs = 1000001"),
    ("[study]\nrays = true\n", "rays = True"),
    ("[study]\nconfigs = 1000000\nrays = 100000\n", "configs = 1000000 x rays = 100000"),
    ("[study]\nseeds = 0\n", "seeds = 0 is not allowed"),
    ("[study]\nseeds = 1001\n", "seeds = 1001 is not allowed"),
    ("[study]\nseeds = [1, 1]\n", "seeds lists 1 twice"),
    ("[study]\nseeds = [-1]\n", "seeds: -1 is not allowed"),
    ("[study]\nseeds = []\n", "seeds = []"),
    ("[study]\nfibers = ['laser']\n", "fibers: 'laser' is not allowed: must be steerable, traditional"),
    ("[study]\nfibers = []\n", "fibers = []"),
    ("[study]\nanatomies = ['no-such-folder']\n", "anatomies: 'no-such-folder' is not allowed"),
    ("[study]\nanatomies = []\n", "anatomies = []"),
    ("[study]\ntarget_regions = ['glottis']\n", "target_regions: 'glottis' is not allowed"),
    ("[study]\nname = 'a b'\n", "name = 'a b'"),
    ('[search]\n"sheath.n_notches" = { low = 6 }\n', "[search] sheath.n_notches needs low and high"),
    ('[search]\n"sheath.n_notches" = { low = 6, high = 9, lo = 1 }\n', "unknown key 'lo'"),
    ('[search]\n"sheath.n_notches" = { low = 9, high = 6 }\n', "sheath.n_notches: low = 9, high = 6"),
    ('[search]\n"sheath.n_notches" = { low = 6.5, high = 9 }\n', "sheath.n_notches.low = 6.5"),
    ('[search]\n"sheath.notch_height_mm" = { low = 0.1, high = 0.3, step = 0.05, log = true }\n',
     "sheath.notch_height_mm: step = 0.05 with log = true"),
    ('[search]\n"sheath.notch_height_mm" = { low = -0.1, high = 0.3 }\n', "sheath.notch_height_mm = -0.1 is not"),
    ('[search]\n"sheath.notch_height" = { low = 0.1, high = 0.3 }\n', "'sheath.notch_height' is not a design key"),
    ('[search]\n"sheath.notch_height_mm" = 0.2\n', "sheath.notch_height_mm = 0.2 is not allowed"),
]


@pytest.mark.parametrize("text, fragment", BAD, ids=[f"bad{i}" for i in range(len(BAD))])
def test_each_bad_input_gets_one_line_naming_it(text, fragment):
    with pytest.raises(ParameterError) as info:
        _study(text)
    message = str(info.value)
    assert fragment in message and message.startswith("s.toml: ") and "\n" not in message


def test_too_many_runs_are_refused_with_the_bound():
    text = '[study]\nseeds = 1000\nanatomies = ["phantom-1", "phantom-2"]\n[grid]\n"sheath.n_notches" = [8, 10, 12]\n'
    with pytest.raises(ParameterError, match=rf"3 designs x 2 anatomies x 2 fibers x 1000 seeds = 12000 runs is "
                                             rf"not allowed: at most {STUDY_RUNS}"):
        _study(text)
    big = "[grid]\n" + "".join(f'"sheath.{k}" = [{", ".join(str(v) for v in vals)}]\n' for k, vals in (
        ("n_notches", range(5, 30)), ("notch_height_mm", [0.1 + i / 100 for i in range(20)]),
        ("notch_spacing_mm", [1.0 + i / 10 for i in range(30)])))
    with pytest.raises(ParameterError, match=rf"\[grid\] has 15000 points: at most {STUDY_RUNS}"):
        _study(big)


def test_all_shared_without_the_shared_folder_is_refused(tmp_path):
    with pytest.raises(ParameterError, match=r"anatomies: 'all-shared' needs the shared data folder"):
        _study("[study]\nanatomies = ['all-shared']\n", shared_root=tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ParameterError, match=r"has no anatomy folders"):
        _study("[study]\nanatomies = ['all-shared']\n", shared_root=tmp_path / "empty")
    (tmp_path / "bare").mkdir()
    with pytest.raises(ParameterError, match=r"the folder .*bare has no anatomy.toml"):
        _study("[study]\nanatomies = ['bare']\n", folder=tmp_path)


def test_files_that_cannot_be_read_or_parsed_are_input_file_errors(tmp_path):
    with pytest.raises(InputFileError, match=r"study file '.*missing.toml' does not exist"):
        load_study(tmp_path / "missing.toml")
    with pytest.raises(InputFileError, match=r"s.toml: not valid TOML"):
        _study("[study\n")


def test_bounds_are_the_coverage_commands():
    from larynx_sim.models.endoscope.instrument_choice import BODIES
    from larynx_sim.sim.coverage import run as coverage

    assert coverage.LIMITS == LIMITS and set(FIBERS) == set(BODIES)


def _header_runs(text: str) -> tuple[int, ...]:
    match = re.search(r"^# runs: (\d+) designs x (\d+) anatomies x (\d+) fibers? x (\d+) seeds? = (\d+)$", text,
                      re.MULTILINE)
    assert match, "the example's header states its runs"
    return tuple(int(g) for g in match.groups())


def _check_example(study):
    designs, anatomies, fibers, seeds, runs = _header_runs(EXAMPLE.read_text(encoding="utf-8"))
    assert (len(study.designs), len(study.anatomies), len(study.fibers), len(study.seeds)) == (
        designs, anatomies, fibers, seeds)
    assert study.n_jobs == designs * anatomies * fibers * seeds == runs
    from larynx_sim.models.sheath.feasibility import assess

    feasible = int(re.search(r"^# feasible: (\d+) designs", EXAMPLE.read_text(encoding="utf-8"), re.MULTILINE).group(1))
    assert sum(assess(point.design).feasible for point in study.designs) == feasible
    assert study.protocol == "paper" and "steerable" in study.fibers
    assert not any("TCGA-BA-4074" in a for a in study.anatomies)  # its start collides


def test_the_shipped_example_parses_and_runs_what_its_header_says(tmp_path):
    ids = ["TCGA-BA-4074", "TCGA-BA-4077", "TCGA-CQ-5331", "larynx2_c2", "larynx3_c1", "larynx5_c1",
           "larynx5_c2", "larynx6a", "larynx7a"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # some grid points are implausible on purpose (design_checks)
        study = load_study(EXAMPLE, shared_root=_fake_shared(tmp_path / "larynx", ids))
    _check_example(study)
    labels = [p.label for p in study.designs]
    assert "n_notches=10, notch_height_mm=0.19, notch_width_mm=0.935" in labels  # the lab's model of the prototype


def test_the_shipped_example_parses_on_the_real_shared_scans():
    if not (SCANS / "larynx2_c2").is_dir():
        pytest.skip("shared scans not available (../shared/data/larynx)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _check_example(load_study(EXAMPLE, shared_root=SCANS))
