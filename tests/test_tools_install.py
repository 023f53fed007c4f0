"""The declared requirements let ``pip install -e ".[zoo]"`` and ``".[test]"`` resolve the same shared versions.

The full check (both commands in a fresh virtualenv, a model saved after the first loaded after the second, and the
resolution of each extra alone) is ``.ci/check_install.sh``, which CI runs; these are its fast, offline parts.
"""

from __future__ import annotations

import configparser
import importlib.metadata as metadata
import subprocess
import sys
from pathlib import Path

from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).parent.parent
OPENCV = {"opencv-python", "opencv-python-headless", "opencv-contrib-python", "opencv-contrib-python-headless"}


def _declared() -> tuple[list[Requirement], dict[str, list[Requirement]]]:
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")

    def parse(text: str) -> list[Requirement]:
        return [Requirement(line) for line in text.strip().splitlines() if line.strip()]

    extras = {name: parse(value) for name, value in config["options.extras_require"].items()}
    return parse(config["options"]["install_requires"]), extras


def _requires(distribution: str) -> list[Requirement]:
    return [Requirement(r) for r in metadata.requires(distribution) or [] if "extra ==" not in r]


def test_the_test_extra_holds_every_zoo_requirement():
    _, extras = _declared()
    test = {str(r) for r in extras["test"]}
    assert {str(r) for r in extras["zoo"]} <= test
    assert {str(r) for r in extras["human"]} <= test


def test_core_asks_for_the_opencv_distribution_robosuite_asks_for():
    core, extras = _declared()
    robosuite = next(r for r in extras["test"] if r.name == "robosuite")
    wanted = {r.name for r in _requires("robosuite") if r.name in OPENCV}
    declared = {r.name for r in core if r.name in OPENCV}
    assert wanted and declared == wanted, (robosuite, wanted, declared)


def test_core_numpy_range_excludes_what_robosuites_pins_exclude():
    """robosuite 1.5.2 pins mink==0.0.5, which caps numpy < 2: the zoo extra alone must not install a numpy 2."""
    core, _ = _declared()
    numpy = next(r for r in core if r.name == "numpy")
    limits = [r for r in _requires("mink") if r.name == "numpy"]
    mink_pin = next(r for r in _requires("robosuite") if r.name == "mink")
    assert metadata.version("mink") in mink_pin.specifier
    for version in ("1.26.4", "2.0.0", "2.4.6"):
        allowed_by_test = all(Version(version) in limit.specifier for limit in limits)
        assert (Version(version) in numpy.specifier) == allowed_by_test, (version, str(numpy), limits)


def test_this_installation_has_one_opencv_and_no_broken_requirement():
    installed = sorted({d.metadata["Name"].lower() for d in metadata.distributions()} & OPENCV)
    assert len(installed) == 1, f"OpenCV distributions installed side by side (they overwrite each other): {installed}"
    check = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout
