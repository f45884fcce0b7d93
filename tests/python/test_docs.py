"""docs/python.md's Jupyter session runs as written, cell after cell."""
import os
import re
import shutil

from matplotlib.figure import Figure

from conftest import SOURCE


def test_the_jupyter_session_runs(tmp_path, monkeypatch):
    text = open(os.path.join(SOURCE, "docs", "python.md")).read()
    cells = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(cells) >= 6
    (tmp_path / "grids").mkdir()
    shutil.copy(os.path.join(SOURCE, "grids", "ranger-paper.yaml"), tmp_path / "grids")
    monkeypatch.chdir(tmp_path)
    scope, shown = {}, []
    for cell in cells:
        *body, last = cell.strip().splitlines()
        exec("\n".join(body), scope)  # noqa: S102 - the documentation's own code
        shown.append(eval(last, scope) if not last.startswith(("plot.save", "ipwalk.write_table")) else exec(last, scope))
    assert scope["report"]["certified"] and not scope["refuted"]["certified"]
    assert any(isinstance(value, Figure) for value in shown)
    assert (tmp_path / "verdict.png").stat().st_size > 0 and "_control" in (tmp_path / "medium.h").read_text()


def readme():
    return open(os.path.join(SOURCE, "README.md")).read()


def test_the_readme_is_short_and_starts_with_the_two_commands():
    lines = readme().splitlines()
    assert len(lines) <= 300, len(lines)
    assert lines[2] == "```sh" and lines[3].startswith("tools/run.sh    # ") and lines[4].startswith("tools/test.sh   # ")


def test_every_docs_page_is_linked_and_every_link_resolves():
    text = readme()
    docs = os.path.join(SOURCE, "docs")
    pages = sorted(f for f in os.listdir(docs) if f.endswith(".md"))
    assert not [p for p in pages if f"](docs/{p})" not in text]
    for name in ["README.md"] + [os.path.join("docs", p) for p in pages]:
        path = os.path.join(SOURCE, name)
        for target in re.findall(r"\]\(([^)\s]+)\)", open(path).read()):
            if re.match(r"[a-z]+:", target):
                continue
            resolved = os.path.join(os.path.dirname(path), target.split("#")[0])
            assert os.path.exists(resolved), (name, target)


def test_the_readmes_robot_is_docs_config_md_s_and_its_python_runs(tmp_path, monkeypatch):
    yaml = re.findall(r"```yaml\n(.*?)```", readme(), re.S)
    config_md = open(os.path.join(SOURCE, "docs", "config.md")).read()
    assert yaml and yaml == re.findall(r"```yaml\n(.*?)```", config_md, re.S)
    (tmp_path / "my-robot.yaml").write_text(yaml[0])
    monkeypatch.chdir(tmp_path)
    (code,) = re.findall(r"```python\n(.*?)```", readme(), re.S)
    exec(code, {})  # noqa: S102 - the README's own code
    assert "_control(" in (tmp_path / "slow.h").read_text()
