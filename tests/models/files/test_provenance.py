import shutil
import subprocess

import cv2
import mujoco
import pytest
import scipy

from larynx_sim.models.files import provenance as machine
from larynx_sim.models.files.provenance import cpu_model, git_revision, machine_description, versions


def test_versions_record_every_library_that_shapes_a_number():
    v = versions()
    assert v["mujoco"] == mujoco.__version__
    assert v["scipy"] == scipy.__version__
    assert v["opencv"].startswith(cv2.__version__)
    for key in ("larynx_sim", "python", "numpy", "trimesh", "coacd", "embreex"):
        assert v[key], key


@pytest.mark.skipif(shutil.which("git") is None, reason="git not installed")
def test_git_revision_names_the_checkout_and_whether_it_is_dirty():
    root = machine.Path(machine.__file__).resolve().parents[2]
    inside = subprocess.run(["git", "-C", str(root), "rev-parse", "--show-toplevel"], capture_output=True, text=True,
                            encoding="utf-8")
    if inside.returncode != 0 or machine.Path(inside.stdout.strip()).resolve() != root:
        assert git_revision() is None
        return
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                          encoding="utf-8").stdout.strip()
    revision = git_revision()
    assert revision["commit"] == head and isinstance(revision["dirty"], bool)


def test_git_revision_is_none_outside_a_checkout(monkeypatch, tmp_path):
    fake = tmp_path / "site-packages" / "larynx_sim" / "sim" / "machine.py"
    monkeypatch.setattr(machine, "__file__", str(fake))
    assert git_revision() is None


def test_machine_names_the_cpu():
    assert cpu_model() and cpu_model() in machine_description()
