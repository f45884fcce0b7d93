"""Shared fixtures: the source tree, the CLI, and one designed controller
(made once per test file by the CLI itself)."""
import json
import os
import subprocess

import pytest

# Under ctest, the tests run against the package `pip install .` put into a venv
# (tests/python/pip_install.sh), not the build tree: make sure of it.
if os.environ.get("IPWALK_EXPECT_INSTALLED"):
    import ipwalk as _installed
    assert _installed.__file__.startswith(os.environ["IPWALK_EXPECT_INSTALLED"] + os.sep), _installed.__file__

SOURCE = os.path.abspath(os.environ.get("IPWALK_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", "..")))
CLI = os.environ.get("IPWALK_CLI", os.path.join(SOURCE, "build", "ipwalk"))
CONFIG = os.path.join(SOURCE, "grids", "ranger-paper.yaml")
CONSTANT = os.path.join(SOURCE, "grids", "constant-p6-phi0.3.csv")  # refuted under ranger-paper
MEDIUM = 1.2786711852544423


def run_cli(*args, check=True):
    """Runs build/ipwalk; returns the CompletedProcess (text mode)."""
    done = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if check and done.returncode not in (0, 1):
        raise AssertionError(f"ipwalk {' '.join(map(str, args))} exited {done.returncode}: {done.stderr}")
    return done


def read_json(path):
    with open(path) as f:
        return json.load(f)


# What only the CLI's files carry: where they came from (the config file's
# path, the command's settings, the command that remakes them) and the
# self-description every export starts with.
PROVENANCE = ("config", "config_file", "settings", "reproduce", "format", "format_version", "ipwalk_version", "units")


def strip_timing(value, top=True):
    """The value without wall-clock fields (seconds, steps_per_second,
    design_seconds), recursively, and without the top-level provenance keys."""
    if isinstance(value, dict):
        return {k: strip_timing(v, False) for k, v in value.items()
                if k not in ("seconds", "steps_per_second", "design_seconds") and not (top and k in PROVENANCE)}
    if isinstance(value, list):
        return [strip_timing(v, False) for v in value]
    return value


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    """`ipwalk design` of the medium target: (output folder, report.json, the exported .json path)."""
    out = tmp_path_factory.mktemp("design")
    run_cli("design", CONFIG, "--target", MEDIUM, "--out", out)
    report = read_json(out / "report.json")
    name = report["controllers"][0]["name"]
    return out, report, str(out / f"{name}.json")
