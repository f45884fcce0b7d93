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
