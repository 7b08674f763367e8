"""sim.studies.sweep_folder: a folder's study record, its lock and who may write it."""

from dataclasses import dataclass, replace

import pytest

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.sheath.design import Design
from larynx_sim.sim.studies.sweep_folder import (
    STUDY_FILE,
    claim_folder,
    prepare_folder,
    read_study_record,
    study_record,
    sweep_lock,
)


@dataclass(frozen=True)
class Point:
    label: str
    design: Design


@dataclass(frozen=True)
class Study:
    name: str = "s"
    source: str = "s.toml"
    designs: tuple = (Point("paper", Design()),)
    anatomies: tuple = ("phantom-1",)
    fibers: tuple = ("steerable",)
    protocol: str = "paper"
    configs: int = 100
    rays: int = 10
    seeds: tuple = (1,)
    target_regions: tuple = ()


def test_the_hash_covers_what_the_study_asks_for_not_where_it_lies():
    base = study_record(Study())
    assert study_record(replace(Study(), source="elsewhere/s.toml")).hash == base.hash
    for change in ({"configs": 200}, {"seeds": (2,)}, {"fibers": ("traditional",)}, {"name": "t"},
                   {"designs": (Point("paper", Design().with_sheath(n_notches=9)),)}):
        assert study_record(replace(Study(), **change)).hash != base.hash, change


def test_a_folder_takes_its_own_study_and_refuses_another(tmp_path):
    out = tmp_path / "out"
    assert claim_folder(out, Study(), set(), resume=False, force=False)  # new: the sweep's own
    prepare_folder(out, Study(), force=False)
    assert read_study_record(out) == study_record(Study()) and (out / STUDY_FILE).is_file()
    assert not claim_folder(out, Study(), set(), resume=True, force=False)
    other = replace(Study(), name="other", configs=200)
    with pytest.raises(ParameterError, match=r"holds study 's' \(s.toml, hash [0-9a-f]{12}\), not study 'other'"):
        claim_folder(out, other, set(), resume=True, force=False)
    assert not claim_folder(out, other, set(), resume=False, force=True)
    (out / "jobs" / "theirs.json").write_text("{}", encoding="utf-8")
    prepare_folder(out, other, force=True)  # replaced whole: nothing of the other study stays
    assert read_study_record(out).name == "other" and not list((out / "jobs").iterdir())


def test_an_older_sweep_without_a_record_is_resumed_only_with_this_studys_jobs(tmp_path):
    out = tmp_path / "out"
    (out / "jobs").mkdir(parents=True)
    (out / "jobs" / "k1.json").write_text("{}", encoding="utf-8")
    assert not claim_folder(out, Study(), {"k1", "k2"}, resume=True, force=False)
    with pytest.raises(ParameterError, match="no study recorded in it"):
        claim_folder(out, Study(), {"k2"}, resume=True, force=False)


def test_the_lock_is_held_once_and_removed(tmp_path):
    out = tmp_path / "out"
    with sweep_lock(out):
        with pytest.raises(ParameterError, match=r"is in use by another sweep \(pid \d+ since"):
            with sweep_lock(out):
                pass
    assert not list(tmp_path.iterdir())  # nothing left beside the folder
    with sweep_lock(out):  # free again
        pass
