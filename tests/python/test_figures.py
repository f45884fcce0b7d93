"""The figures' defects a new user met, each with the check that found it:
legends covering data, the front's certified points, ticks and stars, the
robustness figure's infinite mean and its labels, the switching legend."""
import json

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.spines import Spine
from matplotlib.transforms import Bbox

import ipwalk
from ipwalk import plot
from conftest import CONFIG, CONSTANT, MEDIUM


def drawn(fig):
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def by_gid(fig, prefix):
    return [a for a in fig.findobj() if (a.get_gid() or "").startswith(prefix)]


def legend_overlaps(fig):
    """(legend, artist gid or type) for every data artist (as clipped to its axes) that a legend covers."""
    renderer = drawn(fig)
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    found = []
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            area = ax.get_window_extent(renderer)
            for artist in ax.get_children():
                if not isinstance(artist, (Line2D, Collection, Patch)) or isinstance(artist, Spine) or artist is ax.patch:
                    continue
                if not artist.get_visible():
                    continue
                inside = Bbox.intersection(artist.get_window_extent(renderer), area)
                common = inside and Bbox.intersection(inside, box)
                if common and common.width > 1 and common.height > 1:
                    found.append(artist.get_gid() or type(artist).__name__)
    return found


@pytest.fixture(scope="module")
def refuted():
    return ipwalk.verify(CONFIG, CONSTANT, target=MEDIUM)


def front_report(certified=True, same_star=False):
    def point(k, w):
        p = {"max_steps": k, "width": w, "goal_set": [1.0, 1.0 + w]}
        if certified:
            p.update(certified_goal_set=[1.0, 1.0 + w + 0.01], certified_width=w + 0.01, certified_max_steps=k)
        return p
    controllers = []
    for j, name in enumerate(["slow", "medium", "fast"]):
        widths = [0.5 - 0.1 * k + 0.02 * j for k in range(5)]
        star = 0.3 if same_star else widths[2]
        controllers.append({"name": name, "front": [point(k + 1, w) for k, w in enumerate(widths)], "width": star,
                            "max_steps_to_goal": 3, "width_lower_bound": 0.05 + 0.01 * j})
    return {"controllers": controllers}


def test_front_draws_the_certified_points_of_certify_front():
    fig = plot.front(front_report())
    for c in front_report()["controllers"]:
        (marks,) = by_gid(fig, f"certified:{c['name']}")
        assert list(marks.get_xdata()) == [p["certified_max_steps"] for p in c["front"]]
        assert np.allclose(marks.get_ydata(), [p["certified_width"] for p in c["front"]])
    assert not by_gid(plot.front(front_report(certified=False)), "certified:")


def test_front_ticks_are_whole_steps_and_its_legend_one_column():
    fig = plot.front(front_report())
    drawn(fig)
    ticks = fig.axes[0].get_xticks()
    assert np.allclose(ticks, np.round(ticks)), ticks
    assert fig.axes[0].get_legend()._ncols == 1


def test_front_stars_at_one_point_all_show():
    stars = [by_gid(plot.front(front_report(same_star=True)), f"exported:{n}")[0] for n in ("slow", "medium", "fast")]
    sizes, layers = [s.get_markersize() for s in stars], [s.get_zorder() for s in stars]
    assert sizes == sorted(sizes, reverse=True) and len(set(sizes)) == 3  # later stars smaller ...
    assert layers == sorted(layers) and len(set(layers)) == 3  # ... and on top


def robustness_report(infinite=True):
    bound = lambda lo, hi: {"lower": lo, "estimate": hi if hi is not None else None, "upper": hi}  # noqa: E731
    points = [{"scale": s, "summary": {"mean_steps_to_fall": bound(1e3 / s, None if infinite and s < 1.5 else 1e4 / s),
                                       "fall_within_1000_steps": bound(0.0, 0.1 * s)}} for s in (1.0, 1.25, 1.5, 2.0)]
    return {"tables": [{"table": "a.csv", "points": points}],
            "largest_certified_scale": [{"target": 1.28, "scale": 1.4}, {"target": 0.64, "scale": 1.8}]}


def test_robustness_draws_an_infinite_mean_at_the_top_edge_not_at_1e12():
    fig = plot.robustness(robustness_report())
    top = fig.axes[0]
    low, high = top.get_ylim()
    assert high <= 1e6, high  # a decade above the largest finite value (1e4), not 10^12
    for line in by_gid(fig, "estimate:"):
        assert np.nanmax(line.get_ydata()) <= high
    (marks,) = by_gid(fig, "infinite:")
    assert list(marks.get_xdata()) == [1.0, 1.25] and np.allclose(marks.get_ydata(), high)


def test_robustness_target_labels_clear_the_title():
    fig = plot.robustness(robustness_report())
    renderer = drawn(fig)
    title = fig.axes[0].title.get_window_extent(renderer)
    labels = by_gid(fig, "certified_scale_label")
    assert len(labels) == 2
    for label in labels:
        assert not label.get_window_extent(renderer).overlaps(title)


def test_no_legend_covers_data(designed, refuted):
    out, report, exported = designed
    csv = str(out / (report["controllers"][0]["name"] + ".csv"))
    figures = {
        "tables": plot.tables(CONFIG, [csv, CONSTANT], targets=[MEDIUM, MEDIUM]),
        "returnmap": plot.returnmap(CONFIG, exported),
        "returnmap refuted": plot.returnmap(CONFIG, CONSTANT, target=MEDIUM, report=refuted),
        "verdict": plot.verdict(CONFIG, CONSTANT, target=MEDIUM, report=refuted),
        "trajectories": plot.trajectories(CONFIG, exported, runs=5, steps=10),
        "front": plot.front(front_report()),
        "robustness": plot.robustness(robustness_report()),
    }
    covered = {name: legend_overlaps(fig) for name, fig in figures.items()}
    assert not any(covered.values()), covered


def family(tmp_path, steps):
    members = [{"name": f"m{i}", "target": t, "certified": True} for i, t in enumerate([0.9, 1.2][:len(steps)])]
    path = tmp_path / "family.json"
    path.write_text(json.dumps({"format": "ipwalk-family", "members": members, "switching": {"steps": steps}}))
    return str(path)


def test_switching_says_never_only_when_a_cell_is_hatched(tmp_path):
    fig = plot.switching(family(tmp_path, [[0, 2], [1, 0]]))
    assert not by_gid(fig, "never")
    legend = fig.axes[0].get_legend()
    assert legend is None or not any("never" in t.get_text() for t in legend.get_texts())
    fig = plot.switching(family(tmp_path, [[0, None], [1, 0]]))
    assert by_gid(fig, "never")
    assert any("never" in t.get_text() for t in fig.axes[0].get_legend().get_texts())
