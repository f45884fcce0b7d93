"""What a new user meets first: the config reference (docs/config.md) is the
parser's, misspelt options get a suggestion, implausible values a warning,
--help true types and defaults, and the man page every command."""
import os
import re
import shutil
import subprocess

import pytest

import ipwalk
from conftest import CLI, CONFIG, CONSTANT, SOURCE, run_cli


def documented_keys():
    """{key: default column} of the table in docs/config.md."""
    rows = {}
    for line in open(os.path.join(SOURCE, "docs", "config.md")):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 4 and cells[0].startswith("`") and cells[0].endswith("`"):
            rows[cells[0].strip("`")] = cells[2]
    return rows


def flat(values, prefix=""):
    out = {}
    for k, v in values.items():
        if isinstance(v, dict):
            out.update(flat(v, prefix + k + "."))
        else:
            out[prefix + k] = v
    return out


def without(values, dotted):
    values = {k: (dict(v) if isinstance(v, dict) else v) for k, v in values.items()}
    section, _, key = dotted.rpartition(".")
    (values[section] if section else values).pop(key)
    return values


def test_docs_config_lists_every_key_the_parser_accepts():
    documented = documented_keys()
    full = ipwalk.load_config(CONFIG).to_dict()
    assert set(documented) == set(flat(full)), (set(documented) ^ set(flat(full)))
    for key, default in documented.items():
        if default == "required":
            with pytest.raises(ipwalk.InputError, match=f"missing key '{re.escape(key)}'"):
                ipwalk.config_from_dict(without(full, key))
        elif key != "name":  # the name defaults to the file's stem
            assert flat(ipwalk.config_from_dict(without(full, key)).to_dict())[key] == float(default), key
    values = dict(full, walker=dict(full["walker"], stride=1.0))  # a key the parser does not know
    with pytest.raises(ipwalk.InputError, match="unknown key 'walker.stride'"):
        ipwalk.config_from_dict(values)


def test_an_unknown_option_suggests_the_nearest():
    done = run_cli("design", CONFIG, "--max-step", 4, check=False)
    assert done.returncode == 2
    assert done.stderr.strip() == "ipwalk: error: design: unknown option '--max-step' (did you mean '--max-steps'?)"
    done = run_cli("--verison", check=False)
    assert (done.returncode, done.stderr.strip()) == (2, "ipwalk: error: unknown option '--verison' (did you mean '--version'?)")
    done = run_cli("verify", CONFIG, CONSTANT, "--zzzzzz", check=False)
    assert done.stderr.strip() == "ipwalk: error: verify: unknown option '--zzzzzz' (`ipwalk verify --help` lists them)"
    assert "unknown option" not in run_cli("simulate", CONFIG, CONSTANT, "--runs", -3, check=False).stderr  # a value


def config_with(tmp_path, old, new):
    path = tmp_path / "robot.yaml"
    text = open(CONFIG).read()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, key, hint", [
    ("mass: 9.91", "mass: 30000", "walker.mass", "grams"),
    ("leg_length: 0.96", "leg_length: 96", "walker.leg_length", "centimetres"),
    ("push_off: 0.6082383094018332", "push_off: 8", "disturbance.push_off", "half-width"),
])
def test_implausible_values_are_warned_about(tmp_path, old, new, key, hint):
    path = config_with(tmp_path, old, new)
    done = run_cli("paper-check", path, CONSTANT, "--target", 99, check=False)  # exits early, after the config
    warnings = [line for line in done.stderr.splitlines() if line.startswith("ipwalk: warning:")]
    named = [w for w in warnings if f"key '{key}'" in w]  # (a 96 m leg also makes speed_max implausible)
    assert len(named) == 1 and hint in named[0] and str(path) in named[0], done.stderr
    assert not [w for w in run_cli("paper-check", CONFIG, CONSTANT, "--target", 99, check=False).stderr.splitlines()
                if "warning" in w]


def test_bad_input_names_file_key_and_value(tmp_path):
    path = config_with(tmp_path, "mass: 9.91", "mass: heavy")
    done = run_cli("verify", path, CONSTANT, "--target", 1, check=False)
    assert done.returncode == 2
    assert done.stderr.strip() == f"ipwalk: error: {path}: key 'walker.mass' must be a number, got 'heavy'"


def test_help_shows_true_types_and_defaults():
    limits = run_cli("limits", "--help").stdout
    assert re.search(r"--steps INT.*=none", limits) and "=0\n" not in limits.split("--steps", 1)[1][:60]
    markov = run_cli("markov", "--help").stdout
    assert re.search(r"--bins INT in \[1 - \d+\]=2000", markov) and "TEXT=2000" not in markov
    assert "--scale FLOAT=1" in markov and "{paper,uniform}=paper" in markov
    assert "TEXT=" not in markov and "=[]" not in run_cli("design", "--help").stdout


def commands():
    listed = run_cli("--help").stdout.split("Subcommands:", 1)[1]
    return re.findall(r"^  ([a-z][a-z-]*) ", listed, re.M)


def test_the_man_page_shows_every_command():
    page = os.path.join(os.path.dirname(CLI), "ipwalk.1")
    text = open(page).read()
    names = commands()
    assert len(names) >= 11 and "robustness" in names
    for name in names:
        assert f".SS {name}\n" in text, name
        assert f"ipwalk {name} [OPTIONS]" in text or name == "plot", name
    if shutil.which("man"):
        shown = subprocess.run(["man", "-l", page], capture_output=True, text=True,
                               env=dict(os.environ, MANWIDTH="100")).stdout
        shown = re.sub(".\x08", "", shown)  # no bold overstrikes
        for name in names:
            assert re.search(rf"^\s+{re.escape(name)}\s*$", shown, re.M), name
