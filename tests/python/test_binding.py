"""The Python module returns the same data as the CLI's JSON for the same
inputs, and its step map is the model's."""
import math

import numpy as np
import pytest

import ipwalk
from conftest import CONFIG, CONSTANT, MEDIUM, read_json, run_cli, strip_timing


def test_verify_equals_cli(tmp_path):
    run_cli("verify", CONFIG, CONSTANT, "--target", MEDIUM, "--json", tmp_path / "v.json", "--seed", 3)
    ours = ipwalk.verify(CONFIG, CONSTANT, target=MEDIUM, seed=3)
    assert not ours["certified"] and ours["counterexamples"]
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "v.json"))


def test_verify_takes_the_target_of_a_design_json(designed):
    _, report, exported = designed
    ours = ipwalk.verify(CONFIG, exported)
    assert ours["target"] == report["controllers"][0]["target"]
    assert ours["certified"] and ours["goal_set"] == report["controllers"][0]["goal_set"]


def test_simulate_equals_cli(tmp_path):
    run_cli("simulate", CONFIG, CONSTANT, "--runs", 200, "--steps", 300, "--seed", 5, "--json", tmp_path / "s.json")
    ours = ipwalk.simulate(CONFIG, CONSTANT, runs=200, steps=300, seed=5)
    assert ours["runs"] == 200 and ours["falls"] > 0
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "s.json"))


def test_design_equals_cli(designed):
    out, report, exported = designed
    ours = ipwalk.design(CONFIG, targets=[MEDIUM])
    assert strip_timing(ours["report"]) == strip_timing(report)
    assert len(ours["exports"]) == 1
    assert strip_timing(ours["exports"][0]) == strip_timing(read_json(exported))
    # The exported table reads back as the same table.
    table = ipwalk.table_from_dict(ours["exports"][0])
    assert np.array_equal(table.omega, ipwalk.read_table(str(out / (report["controllers"][0]["name"] + ".csv"))).omega)


def test_limits_equals_cli(tmp_path):
    run_cli("limits", CONFIG, "--target", MEDIUM, "--json", tmp_path / "l.json")
    ours = ipwalk.limits(CONFIG, targets=[MEDIUM])
    assert ours["targets"][0]["width_lower_bound"] > 0
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "l.json"))


def test_limits_steps_equals_cli(tmp_path):
    slow = 0.6393355926272212
    run_cli("limits", CONFIG, "--target", slow, "--steps", 3, "--json", tmp_path / "l.json")
    ours = ipwalk.limits(CONFIG, targets=[slow], steps=3)
    bound = ours["targets"][0]["steps_width_lower_bound"]
    assert bound["steps"] == 3 and bound["bound"] >= ours["targets"][0]["width_lower_bound"]
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "l.json"))


def test_nlp_equals_cli(tmp_path):
    run_cli("nlp", CONFIG, "--points", 6, "--out", tmp_path)
    ours = ipwalk.nlp(CONFIG, points=6)
    assert len(ours["controllers"]) == 3
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "report.json"))


def test_compare_equals_cli(tmp_path):
    # One target keeps it short: the config's text with its targets line replaced.
    text = open(CONFIG).read()
    start = text.index("\ntargets:")
    config = tmp_path / "one-target.yaml"
    config.write_text(text[:start] + f"\ntargets: [{MEDIUM!r}]" + text[text.index("\n", start + 1):])
    run_cli("compare", config, "--table", CONSTANT, "--json", tmp_path / "c.json", "--runs", 20, "--steps", 50,
            "--seed", 2)
    ours = ipwalk.compare(str(config), table=CONSTANT, runs=20, steps=50, seed=2)
    assert len(ours["targets"]) == 1 and ours["targets"][0]["table_name"] == "constant-p6-phi0.3.csv"
    assert ours["targets"][0]["engine"]["certified"] and not ours["targets"][0]["table"]["certified"]
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "c.json"))


def test_step_replays_every_counterexample():
    config = ipwalk.load_config(CONFIG)
    report = ipwalk.verify(config, CONSTANT, target=MEDIUM)
    ces = report["counterexamples"]
    assert len(ces) > 10
    s = ipwalk.step(config, [c["omega"] for c in ces], [c["p"] for c in ces], [c["phi"] for c in ces],
                    [c["l"] for c in ces])
    assert list(s["mode"]) == [c["mode"] for c in ces]
    index = [ipwalk.FAILURE_MODES.index(c["mode"]) for c in ces]
    assert np.allclose(s["margins"][np.arange(len(ces)), index], [c["margin"] for c in ces], rtol=1e-6, atol=1e-9)
    one = ipwalk.step(config, **{k: ces[0][k] for k in ("omega", "p", "phi", "l")})
    assert one["mode"] == ces[0]["mode"] and isinstance(one["omega_next"], float)


def test_step_is_the_model_and_broadcasts():
    config = ipwalk.load_config(CONFIG)
    g, m = 9.81, 9.91
    omega = np.linspace(0.2, 2.0, 7)[:, None]
    p = np.array([0.0, 3.0, 8.0])
    phi, leg = 0.25, np.array([[0.93], [0.96], [0.99], [0.95], [0.94], [0.97], [0.98]])
    s = ipwalk.step(config, omega, p, phi, leg)
    assert s["omega_next"].shape == (7, 3) and s["margins"].shape == (7, 3, 4) and s["mode"].shape == (7, 3)
    drop = 2 * (g / leg) * (1 - math.cos(phi))
    minus = np.sqrt(omega**2 + drop)
    plus = minus * math.cos(2 * phi) + p / (m * leg) * math.sin(2 * phi)
    ok = plus**2 > drop
    assert ok.any() and not ok.all()
    assert np.allclose(s["omega_minus"], minus) and np.allclose(s["omega_plus"], plus)
    assert np.allclose(s["omega_next"][ok], np.sqrt(np.where(ok, plus**2 - drop, 0.0))[ok])
    heel = m * leg * minus * math.sin(2 * phi) - p * math.cos(2 * phi)
    assert np.allclose(s["margins"][..., 1], heel)
    flight = np.sqrt((g / leg) * math.cos(phi))
    for i in range(7):
        for j in range(3):
            fails = [minus[i, 0] >= flight[i, 0], heel[i, j] <= 0, plus[i, j] >= flight[i, 0],
                     plus[i, j] <= math.sqrt(drop[i, 0])]
            expected = ipwalk.FAILURE_MODES[fails.index(True)] if any(fails) else None
            assert s["mode"][i, j] == expected


def test_config_from_dict_and_errors(tmp_path):
    loaded = ipwalk.load_config(CONFIG)
    values = loaded.to_dict()
    # The JSON form uses the parameter file's own key names: it reads back as a config.
    assert ipwalk.config_from_dict(values).to_dict() == loaded.to_dict()
    values["walker"]["mass"] = -1.0
    with pytest.raises(ipwalk.InputError, match="walker.mass"):
        ipwalk.config_from_dict(values)
    with pytest.raises(ipwalk.InputError, match="no-such.yaml"):
        ipwalk.load_config(str(tmp_path / "no-such.yaml"))


def test_tables_write_and_read_back(tmp_path):
    table = ipwalk.read_table(CONSTANT)
    for ext in ("csv", "json", "mat"):
        ipwalk.write_table(table, tmp_path / f"t.{ext}", target=MEDIUM)
        again = ipwalk.read_table(str(tmp_path / f"t.{ext}"), MEDIUM)
        assert np.array_equal(again.omega, table.omega) and np.array_equal(again.p, table.p)
        assert np.array_equal(again.phi, table.phi)
    ipwalk.write_table(table, tmp_path / "t.h")
    assert "t_control" in (tmp_path / "t.h").read_text()
    (tmp_path / "bad.json").write_text('{"omega": [0, 1], "p": [1, 2]}')
    with pytest.raises(ipwalk.InputError, match="bad.json.*phi"):
        ipwalk.read_table(str(tmp_path / "bad.json"))
    p, phi = table.at(np.array([-1.0, 0.5, 99.0]))
    assert np.allclose(p, 6.0) and np.allclose(phi, 0.3)


def test_markov_equals_cli(tmp_path):
    ours = ipwalk.markov(CONFIG, CONSTANT, target=1.2786711852544423, bins=200)
    run_cli("markov", CONFIG, CONSTANT, "--target", "1.2786711852544423", "--bins", "200", "--json", tmp_path / "m.json")
    assert strip_timing(ours) == strip_timing(read_json(tmp_path / "m.json"))
    # A table that falls from standstill: a positive proved fall probability within 1000 steps.
    assert ours["summary"]["fall_within_1000_steps"]["lower"] > 0
