"""The installed package: public names, version, typing files, and the README's
list of system packages agreeing with scripts/debian-packages.txt."""

from importlib import resources
from pathlib import Path

import mlr

ROOT = Path(__file__).resolve().parents[2]


def test_public_names():
    for name in mlr.__all__:
        assert hasattr(mlr, name), name
    assert mlr.__version__ == "0.1.0"


def test_typing_files_are_installed():
    files = resources.files("mlr")
    assert (files / "py.typed").is_file()
    assert (files / "_core.pyi").is_file()


def test_cpu_info():
    info = mlr.cpu_info()
    assert info["active"] in info["supported"] and info["supported"][0] == "scalar"
    assert info["threads"] >= 1


def test_readme_names_every_debian_package():
    listed = [line.strip() for line in (ROOT / "scripts" / "debian-packages.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#")]
    readme = (ROOT / "README.md").read_text()
    missing = [p for p in listed if f"`{p}`" not in readme]
    assert not missing, f"README.md does not name {missing}"
