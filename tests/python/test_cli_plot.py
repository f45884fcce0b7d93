"""`ipwalk plot KIND ...` from the shell: figures written, bad input exits 2
with a message naming the file, key or value, and no Python traceback."""
import json

import pytest

from ipwalk import plot
from conftest import CONFIG, CONSTANT, MEDIUM, run_cli


def test_acceptance_returnmap(designed, tmp_path):
    _, _, exported = designed
    out = tmp_path / "fig5.png"
    done = run_cli("plot", "returnmap", CONFIG, exported, "--out", out)
    assert done.returncode == 0, done.stderr
    assert out.read_bytes().startswith(b"\x89PNG") and str(out) in done.stdout


def test_pdf_from_the_shell(tmp_path):
    out = tmp_path / "f.pdf"
    done = run_cli("plot", "trajectories", CONFIG, CONSTANT, "--target", MEDIUM, "--runs", 5, "--out", out)
    assert done.returncode == 0, done.stderr
    assert out.read_bytes().startswith(b"%PDF")


def bad(*args):
    """Through the CLI binary (exec of python3 -m ipwalk.plot)."""
    done = run_cli("plot", *map(str, args), check=False)
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert "Traceback" not in done.stderr
    return done.stderr


def test_bad_input_through_the_cli_exits_2(tmp_path):
    out = tmp_path / "x.png"
    assert "invalid choice: 'fig5'" in bad("fig5", CONFIG, CONSTANT, "--out", out)
    assert "no-such.csv: no such file" in bad("returnmap", CONFIG, tmp_path / "no-such.csv", "--out", out)
    assert not out.exists()


def bad_main(capsys, *args):
    """The same entry point in-process (plot.main), faster than a new interpreter per case."""
    assert plot.main([str(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ipwalk plot: error: ") and "Traceback" not in err
    return err


def test_bad_input_exits_2(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert "x.jpg" in bad_main(capsys, "returnmap", CONFIG, CONSTANT, "--target", MEDIUM, "--out", tmp_path / "x.jpg")
    assert "--target" in bad_main(capsys, "returnmap", CONFIG, CONSTANT, "--out", out)  # a .csv carries no target
    table = tmp_path / "no-phi.json"
    table.write_text(json.dumps({"omega": [0, 2.5], "p": [1, 1]}))
    message = bad_main(capsys, "returnmap", CONFIG, table, "--target", MEDIUM, "--out", out)
    assert "no-phi.json" in message and "phi" in message
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"config": "x"}))
    assert "report.json: missing key 'controllers'" in bad_main(capsys, "front", report, "--out", out)
    family = tmp_path / "family.json"
    family.write_text(json.dumps({"format": "ipwalk-family", "members": []}))
    assert "family.json: missing key 'switching'" in bad_main(capsys, "switching", family, "--out", out)
    family.write_text("{not json")
    assert "family.json: not a readable JSON file" in bad_main(capsys, "switching", family, "--out", out)
    assert "no-such.yaml: no such file" in bad_main(capsys, "tables", tmp_path / "no-such.yaml", CONSTANT, "--out", out)
    with pytest.raises(SystemExit) as usage:  # argparse: a usage error, exit 2
        plot.main(["returnmap", str(CONFIG)])
    assert usage.value.code == 2 and "--out" in capsys.readouterr().err
    assert not out.exists()


def test_the_top_level_help_names_every_kind():
    # A review found `ipwalk --help` without `robustness`.
    done = run_cli("--help")
    assert done.returncode == 0, done.stderr
    line = next(l for l in done.stdout.splitlines() if l.strip().startswith("plot "))
    listed = line.split("KIND one of", 1)[1].split(";", 1)[0]
    assert [k.strip() for k in listed.split(",")] == list(plot.KINDS), line
