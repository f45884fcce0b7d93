"""The Python API as a Python user expects it: a version, every command, tables
in every natural form, real signatures and docstrings, one-line InputErrors,
Figures, and matplotlib's backend left alone."""
import inspect
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import ipwalk
from ipwalk import plot
from conftest import CONFIG, CONSTANT, MEDIUM, SOURCE, read_json, run_cli, strip_timing


def test_version_is_the_projects():
    text = open(os.path.join(SOURCE, "CMakeLists.txt")).read()
    assert ipwalk.__version__ == re.search(r"project\(ipwalk VERSION ([0-9.]+)", text).group(1)
    assert run_cli("--version").stdout.strip() == f"ipwalk {ipwalk.__version__}"


def test_verify_takes_a_design_export_with_its_target():
    exported = ipwalk.design(CONFIG, targets=[MEDIUM])["exports"][0]
    report = ipwalk.verify(CONFIG, exported)  # failed: "a target speed is required"
    assert report["target"] == exported["target"] and report["certified"]
    assert ipwalk.markov(CONFIG, exported, bins=100)["steps_to_goal"] is not None  # with its target: a goal set
    assert ipwalk.paper_check(CONFIG, exported)["target"] == exported["target"]


def test_design_takes_the_clis_objective_safe_scale_and_slope_limits(tmp_path):
    ours = ipwalk.design(CONFIG, targets=[MEDIUM], objective="width", safe_scale=1.0, max_slope_push_off=50.0,
                         max_slope_step_angle=2.0)["exports"][0]
    run_cli("design", CONFIG, "--target", str(MEDIUM), "--objective", "width", "--safe-scale", "1",
            "--max-slope-push-off", "50", "--max-slope-step-angle", "2", "--out", str(tmp_path))
    cli = read_json(str(tmp_path / (ours["name"] + ".json")))
    assert ours["safe_scale"] == cli["safe_scale"] == 1.0
    assert ours["p"] == cli["p"] and ours["omega"] == cli["omega"]
    assert ours["steepest_slope"]["push_off"] <= 50.0 and ours["steepest_slope"]["step_angle"] <= 2.0
    assert ours["certificate"]["certified"]
    for bad in (dict(objective="narrow"), dict(safe_scale="big"), dict(safe_scale=0.5), dict(max_slope_push_off=-1.0)):
        with pytest.raises(ipwalk.InputError):
            ipwalk.design(CONFIG, targets=[MEDIUM], **bad)


def test_tables_as_arrays_lists_and_dicts_of_arrays():
    t = ipwalk.read_table(CONSTANT)
    rows = np.column_stack([t.omega, t.p, t.phi])
    forms = [rows, rows.tolist(), {"omega": t.omega, "p": t.p, "phi": t.phi},
             {"omega": list(t.omega), "p": np.float64(6.0) + 0 * t.p, "phi": t.phi.astype(np.float32).astype(float)},
             {"table": {"omega": t.omega, "p": t.p, "phi": t.phi}}]
    expected = ipwalk.verify(CONFIG, CONSTANT, target=MEDIUM)
    for form in forms:
        table = ipwalk.as_table(form)
        assert np.array_equal(table.omega, t.omega) and np.allclose(table.p, t.p) and np.allclose(table.phi, t.phi)
    assert ipwalk.verify(CONFIG, forms[2], target=MEDIUM)["cells"] == expected["cells"]
    with pytest.raises(ipwalk.InputError, match=r"shape \(n, 3\)"):
        ipwalk.as_table(np.zeros((4, 2)))


def test_a_config_dict_of_numpy_numbers():
    values = ipwalk.load_config(CONFIG).to_dict()
    values["targets"] = np.array(values["targets"])
    values["walker"]["mass"] = np.float64(values["walker"]["mass"])
    assert ipwalk.config_from_dict(values).to_dict() == ipwalk.load_config(CONFIG).to_dict()


def test_implausible_values_warn_as_the_cli_does():
    values = ipwalk.load_config(CONFIG).to_dict()
    values["walker"]["mass"] = 30000.0
    with pytest.warns(UserWarning, match=r"<dict>: key 'walker.mass' = 30000 kg .*grams"):
        config = ipwalk.config_from_dict(values)
    assert len(config.warnings) == 1 and not ipwalk.load_config(CONFIG).warnings


def test_what_json_cannot_hold_is_a_one_line_input_error():
    with pytest.raises(ipwalk.InputError) as e:
        ipwalk.table_from_dict({"omega": [0, 1], "p": [1, 1], "phi": [0.2, object()]})
    message = str(e.value)
    assert "not representable as JSON" in message and "Traceback" not in message and "\n" not in message


def test_input_errors_are_the_clis_one_line_message(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(open(CONFIG).read().replace("mass: 9.91", "mass: -3"))
    with pytest.raises(ipwalk.InputError) as e:
        ipwalk.load_config(str(bad))
    assert isinstance(e.value, ValueError)
    done = run_cli("verify", bad, CONSTANT, "--target", MEDIUM, check=False)
    assert done.returncode == 2
    assert done.stderr.strip() == f"ipwalk: error: {e.value}"


def test_family_is_the_clis(tmp_path):
    ours = ipwalk.family(CONFIG, "1.1:1.3:2")
    run_cli("family", CONFIG, "--targets", "1.1:1.3:2", "--out", tmp_path)
    theirs = read_json(tmp_path / "family.json")
    assert [m["target"] for m in ours["members"]] == [1.1, 1.3]
    assert strip_timing(ours) == strip_timing(theirs)
    assert strip_timing(ipwalk.family(CONFIG, [1.1, 1.3])["members"]) == strip_timing(ours["members"])


def public_functions():
    for name in ipwalk.__all__:
        value = getattr(ipwalk, name)
        if callable(value) and not isinstance(value, type):
            yield f"ipwalk.{name}", value
    for name in ("save", "simulate_trajectories", "main", *plot.KINDS):
        yield f"ipwalk.plot.{name}", getattr(plot, name)


@pytest.mark.parametrize("name, function", list(public_functions()))
def test_every_public_function_has_a_real_signature_and_a_docstring(name, function):
    assert (function.__doc__ or "").strip(), name
    try:
        parameters = list(inspect.signature(function).parameters.values())
        assert not any(p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in parameters), (name, parameters)
    except ValueError:  # a pybind11 function: its signature is the docstring's first line, with names
        first = function.__doc__.splitlines()[0]
        assert "(" in first and "arg0" not in first, (name, first)


def test_docstrings_are_current():
    assert "MODEL.md" not in ipwalk.step.__doc__ and "docs/model.md" in ipwalk.step.__doc__
    assert os.path.isfile(os.path.join(SOURCE, "docs", "model.md"))
    doc = ipwalk.Config.to_dict.__doc__
    assert "l, p, phi, omega" not in doc
    disturbance = ipwalk.load_config(CONFIG).to_dict()["disturbance"]
    assert all(key in doc for key in disturbance), (doc, list(disturbance))


def test_figures_are_figures_and_the_backend_is_left_alone():
    code = ("import matplotlib; matplotlib.use('svg'); import ipwalk.plot as p; "
            "from matplotlib.figure import Figure; "
            "f = p.switching({'format': 'ipwalk-family', 'members': [{'target': 1.0}], 'switching': {'steps': [[0]]}}); "
            "assert isinstance(f, Figure), type(f); print(matplotlib.get_backend())")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=os.path.dirname(__file__))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "svg"
