"""The paper's figures and ipwalk's own, drawn with matplotlib.

Each figure function returns a matplotlib Figure (no pyplot state, and the
backend is left as the user set it: in Jupyter the Figure displays inline);
`save` writes it as .png, .svg or .pdf. Legends sit outside the plotting
area, so that they cover no data. From the shell::

    ipwalk plot KIND ... --out FILE.png        (or: python3 -m ipwalk.plot KIND ...)

KIND: tables, returnmap, verdict, trajectories, front, switching, robustness.
Series carry a `gid` (e.g. "nominal", "envelope", "goal_set") so that tests
and scripts can find them.
"""
import argparse
import functools
import json
import os
import sys

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import MaxNLocator

import ipwalk

KINDS = ("tables", "returnmap", "verdict", "trajectories", "front", "switching", "robustness")
FORMATS = (".png", ".svg", ".pdf")

#: One style for every figure: readable at 100 % in a paper (6.4 x 4 in, 10 pt).
STYLE = {
    "font.size": 10, "axes.titlesize": 10, "axes.labelsize": 10, "legend.fontsize": 8.5,
    "xtick.labelsize": 9, "ytick.labelsize": 9, "axes.grid": True, "grid.alpha": 0.3,
    "lines.linewidth": 1.6, "savefig.dpi": 200, "savefig.bbox": "tight", "legend.framealpha": 0.9,
}
#: Colours: goal set, viable set, certified envelope, verdicts, series.
COLORS = {"goal": "#2ca02c", "viable": "#1f77b4", "envelope": "#9ecae1", "nominal": "#08306b",
          "safe": "#74c476", "fails": "#d62728", "unknown": "#ff7f0e", "bound": "#444444"}
SERIES = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"]
MODE_MARKERS = {"flight_early": "^", "heel_strike": "X", "flight_late": "v", "fall_back": "o"}
SPEED = "rad/s"


def _figure(rows=1, height=4.0, sharex=True, ratios=None, width=6.4):
    with matplotlib.rc_context(STYLE):
        fig = Figure(figsize=(width, height), layout="constrained")
        axes = fig.subplots(rows, 1, sharex=sharex, squeeze=False,
                            gridspec_kw={"height_ratios": ratios} if ratios else None)[:, 0]
    return fig, list(axes)


def _styled(draw):
    """Runs a drawing function under STYLE (fonts, grid, line widths)."""
    @functools.wraps(draw)  # the real signature and docstring
    def wrapper(*args, **kwargs):
        with matplotlib.rc_context(STYLE):
            return draw(*args, **kwargs)
    return wrapper


def _legend_outside(ax, **kwargs):
    """The axes' legend to the right of its plotting area (it covers no data)."""
    kwargs.setdefault("fontsize", 7.5)
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kwargs)


def save(fig, path):
    """Writes the figure; the format follows the extension (.png, .svg, .pdf)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ipwalk.InputError(f"{path}: unknown figure format '{ext}' (use .png, .svg or .pdf)")
    with matplotlib.rc_context(STYLE):
        fig.savefig(path)
    return path


def _require(data, key, source):
    """data[key] for a dict read from `source`, or InputError naming both."""
    if not isinstance(data, dict) or key not in data:
        raise ipwalk.InputError(f"{source}: missing key '{key}'")
    return data[key]


def _read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except FileNotFoundError:
        raise ipwalk.InputError(f"{path}: no such file") from None
    except (OSError, ValueError) as e:
        raise ipwalk.InputError(f"{path}: not a readable JSON file ({e})") from None


def _label(table, target=None):
    if isinstance(table, (str, os.PathLike)):
        name = os.path.splitext(os.path.basename(os.fspath(table)))[0]
    else:
        name = "table"
    return f"{name} (target {target:.3f} {SPEED})" if target is not None else name


def _spans(cells, keep):
    """Maximal speed intervals [lo, hi] of consecutive cells for which keep(cell)."""
    runs = []
    for c in cells:
        if not keep(c):
            continue
        if runs and abs(runs[-1][1] - c["lo"]) < 1e-12:
            runs[-1][1] = c["hi"]
        else:
            runs.append([c["lo"], c["hi"]])
    return runs


def _goal_band(ax, goal, vertical=True, horizontal=False, label="goal set"):
    if not goal:
        return
    if vertical:
        ax.axvspan(goal[0], goal[1], color=COLORS["goal"], alpha=0.18, lw=0, label=label, gid="goal_set", zorder=0)
        label = None
    if horizontal:
        ax.axhspan(goal[0], goal[1], color=COLORS["goal"], alpha=0.18, lw=0, label=label, gid="goal_set_next",
                   zorder=0)
        for edge in goal:  # the edges stay visible over other bands
            ax.axhline(edge, color=COLORS["goal"], lw=0.9, alpha=0.9, zorder=3, gid="goal_set_edge")


def _title(label, report):
    verdict = "certified" if report["certified"] else "NOT certified"
    goal = report["goal_set"]
    text = f"goal set [{goal[0]:.3f}, {goal[1]:.3f}] {SPEED}" if goal else "no goal set"
    steps = report["max_steps_to_goal"]
    return f"{label}: {verdict}, {text}, worst-case steps {steps if steps is not None else 'none'}"


@_styled
def tables(config, table_list, labels=None, targets=None):
    """Paper Fig. 3 and 4: push-off p(omega) and step angle phi(omega) of one or more tables."""
    config = ipwalk._config(config)
    fig, (ax_p, ax_phi) = _figure(2, height=5.0, width=8.4)
    for k, table in enumerate(table_list):
        target = targets[k] if targets else ipwalk.table_target(table)
        t = ipwalk.as_table(table, config, target)
        label = labels[k] if labels else _label(table, target)
        color = SERIES[k % len(SERIES)]
        ax_p.plot(t.omega, t.p, "-", marker=".", ms=4, color=color, label=label, gid=f"p:{label}")
        ax_phi.plot(t.omega, t.phi, "-", marker=".", ms=4, color=color, label=label, gid=f"phi:{label}")
        if target is not None:
            for ax in (ax_p, ax_phi):
                ax.axvline(target, color=color, ls=":", lw=1.0)
    ax_p.axhline(config.push_off_max, color=COLORS["bound"], ls="--", lw=1.0, label="actuator limit", gid="p_max")
    ax_phi.axhline(config.step_angle_max, color=COLORS["bound"], ls="--", lw=1.0, label="actuator limit",
                   gid="phi_max")
    ax_p.set_ylabel("push-off p (kg m/s)")
    ax_phi.set_ylabel(r"step angle $\varphi$ (rad)")
    ax_phi.set_xlabel(f"measured mid-stance speed $\\hat{{\\omega}}$ ({SPEED})")
    ax_p.set_title("controller tables (dotted: target speeds)")
    ax_phi.set_xlim(0, config.speed_max)
    _legend_outside(ax_p, fontsize=8)
    return fig


def _verified(config, table, target, report, cells=None):
    target = ipwalk._resolve_target(table, target)
    t = ipwalk.as_table(table, config, target)
    if report is None:
        report = ipwalk.verify(config, t, target, cells=cells)
    return t, target, report


def _envelope(ax, cells):
    """The verifier's certified next-speed enclosure of each true-speed cell, as a band."""
    x, lo, hi = [], [], []
    for c in cells:
        nxt = c["next"] if c["next"] is not None else [np.nan, np.nan]
        x += [c["lo"], c["hi"]]
        lo += [nxt[0]] * 2
        hi += [nxt[1]] * 2
    ax.fill_between(x, lo, hi, color=COLORS["envelope"], alpha=0.85, lw=0,
                    label="proved bounds over D (fall-free steps, per cell)",
                    gid="envelope")


def _nominal(ax, config, t, n=800):
    """The undisturbed closed loop omega -> omega_next (measured = true)."""
    omega = np.linspace(0.0, config.speed_max, n)
    s = ipwalk.closed_loop_step(config, t, omega)
    nxt = np.where(np.array([m is None for m in s["mode"]]), s["omega_next"], np.nan)
    ax.plot(omega, nxt, color=COLORS["nominal"], label="no disturbance", gid="nominal")


def _counterexamples(ax, report, y=None):
    """Each counterexample at its true speed, one marker per failure mode."""
    ces = report["counterexamples"]
    for mode, marker in MODE_MARKERS.items():
        xs = [c["omega"] for c in ces if c["mode"] == mode]
        if not xs:
            continue
        ys = [y(mode) for _ in xs] if callable(y) else np.zeros(len(xs))
        ax.scatter(xs, ys, marker=marker, s=28, color=COLORS["fails"], zorder=5, clip_on=False,
                   label=f"counterexample: {mode.replace('_', ' ')}", gid=f"counterexamples:{mode}")


@_styled
def returnmap(config, table, target=None, report=None, cells=None):
    """Paper Fig. 5: next true speed against the speed at step k, with the verifier's
    certified envelope per true-speed cell (all of D, measurement errors included),
    the undisturbed curve, the goal and viable sets and the diagonals."""
    config = ipwalk._config(config)
    t, target, report = _verified(config, table, target, report, cells)
    fig, (ax,) = _figure(1, height=5.0, width=9.0)
    w = config.speed_max
    _envelope(ax, report["cells"])
    _nominal(ax, config, t)
    _goal_band(ax, report["goal_set"], horizontal=True, label="goal set (proved invariant)")
    ax.plot([0, w], [0, w], "k--", lw=1.0, label=r"$\omega_{k+1} = \omega_k$", gid="diagonal")
    ax.plot([0, w], [2 * target, 2 * target - w], color="0.45", ls="--", lw=1.0,
            label=r"speed error unchanged, $\omega_{k+1} = 2\omega^* - \omega_k$", gid="antidiagonal")
    ax.axhline(target, color=COLORS["goal"], ls=":", lw=1.2, label=f"target {target:.3f} {SPEED}", gid="target")
    for k, (lo, hi) in enumerate(report["viable_set"]):
        ax.plot([lo, hi], [0.012 * w] * 2, color=COLORS["viable"], lw=5, solid_capstyle="butt",
                label="viable set (proved)" if k == 0 else None, gid="viable_set")
    for k, (lo, hi) in enumerate(_spans(report["cells"], lambda c: c["status"] == "fails")):
        ax.axvspan(lo, hi, color=COLORS["fails"], alpha=0.1, lw=0, zorder=0, gid="refuted",
                   label="refuted: some step falls" if k == 0 else None)
    _counterexamples(ax, report)
    ax.set_xlim(0, w)
    ax.set_ylim(0, w)
    ax.set_aspect("equal")
    ax.set_xlabel(f"true mid-stance speed at step k, $\\omega_k$ ({SPEED})")
    ax.set_ylabel(f"mid-stance speed at step k+1, $\\omega_{{k+1}}$ ({SPEED})")
    ax.set_title(_title(_label(table), report), fontsize=9)
    _legend_outside(ax)
    return fig


@_styled
def verdict(config, table, target=None, report=None, cells=None):
    """The verifier's verdict along the true-speed axis (proved / refuted / unknown),
    counterexamples marked by failure mode, and the worst-case steps to the goal set."""
    config = ipwalk._config(config)
    _, target, report = _verified(config, table, target, report, cells)
    fig, (ax, ax_steps) = _figure(2, height=4.6, ratios=[1.2, 1], width=8.4)
    rows = {"verdict": 4}
    rows.update({mode: 3 - i for i, mode in enumerate(MODE_MARKERS)})
    names = {"safe": "proved fall-free", "fails": "refuted", "unknown": "unknown"}
    for status, name in names.items():
        spans = _spans(report["cells"], lambda c, s=status: c["status"] == s)
        ax.broken_barh([(lo, hi - lo) for lo, hi in spans], (rows["verdict"] - 0.35, 0.7),
                       color=COLORS[status], label=name, gid=f"verdict:{status}")
    _counterexamples(ax, report, y=lambda mode: rows[mode])
    _goal_band(ax, report["goal_set"])
    ax.set_yticks(list(rows.values()), ["verdict"] + [f"falls: {m.replace('_', ' ')}" for m in MODE_MARKERS])
    ax.set_ylim(-0.7, 4.7)
    ax.grid(axis="y", visible=False)
    ax.set_title(_title(_label(table), report), fontsize=9)
    _legend_outside(ax)
    _steps_panel(ax_steps, report)
    ax_steps.set_xlim(0, config.speed_max)
    ax_steps.set_xlabel(f"true mid-stance speed $\\omega$ ({SPEED})")
    return fig


def _steps_panel(ax, report):
    """Worst-case steps to the goal set per cell; 'never' drawn on top."""
    cells = report["cells"]
    finite = [c["steps_to_goal"] for c in cells if c["steps_to_goal"] is not None]
    never = (max(finite) if finite else 0) + 1
    x, y = [], []
    for c in cells:
        x += [c["lo"], c["hi"]]
        y += [c["steps_to_goal"] if c["steps_to_goal"] is not None else np.nan] * 2
    ax.plot(x, y, color=COLORS["nominal"], label="worst-case steps to the goal set", gid="steps_to_goal")
    spans = _spans(cells, lambda c: c["steps_to_goal"] is None)
    for k, (lo, hi) in enumerate(spans):
        ax.plot([lo, hi], [never, never], color=COLORS["fails"], lw=4, solid_capstyle="butt",
                label="never (not proved to arrive)" if k == 0 else None, gid="steps_never")
    ax.set_ylim(-0.3, never + 0.5)
    ticks = list(range(0, never, max(1, never // 6))) + [never]
    ax.set_yticks(ticks, [str(t) for t in ticks[:-1]] + ["never"])
    ax.set_ylabel("worst-case steps")
    _legend_outside(ax)


def simulate_trajectories(config, table, runs=20, steps=30, seed=1):
    """Monte Carlo runs of the paper's protocol with numpy and ipwalk.step: start speed
    uniform on [0, speed_max], dl drawn once per run, dp, dphi, domega every step.
    Returns (speeds, fell): speeds[r, k] (NaN after a fall), fell[r] the step index or -1."""
    config = ipwalk._config(config)
    d = config.to_dict()["disturbance"]
    rng = np.random.default_rng(seed)
    speeds = np.full((runs, steps + 1), np.nan)
    speeds[:, 0] = rng.uniform(0.0, config.speed_max, runs)
    dl = rng.uniform(-d["leg_length"], d["leg_length"], runs)
    fell = np.full(runs, -1)
    alive = np.ones(runs, bool)
    for k in range(steps):
        e = rng.uniform(-1.0, 1.0, (3, runs)) * np.array([[d["push_off"]], [d["step_angle"]], [d["speed"]]])
        s = ipwalk.closed_loop_step(config, table, speeds[:, k], dl, e[0], e[1], e[2])
        falls = alive & np.array([m is not None for m in s["mode"]])
        fell[falls] = k
        alive &= ~falls
        speeds[alive, k + 1] = s["omega_next"][alive]
    return speeds, fell


@_styled
def trajectories(config, table, target=None, runs=20, steps=30, seed=1, report=None):
    """Monte Carlo trajectories (speed against step) with the certified goal set."""
    config = ipwalk._config(config)
    t, target, report = _verified(config, table, target, report)
    speeds, fell = simulate_trajectories(config, t, runs, steps, seed)
    fig, (ax,) = _figure(1, height=4.0, width=8.0)
    _goal_band(ax, report["goal_set"], vertical=False, horizontal=True, label="goal set (proved invariant)")
    ax.axhline(target, color=COLORS["goal"], ls=":", lw=1.2, label=f"target {target:.3f} {SPEED}", gid="target")
    k = np.arange(steps + 1)
    for r in range(runs):
        ax.plot(k, speeds[r], color=SERIES[0], lw=0.8, alpha=0.6, gid="trajectory",
                label=f"{runs} runs, random errors in D" if r == 0 else None)
    if (fell >= 0).any():
        rows = np.nonzero(fell >= 0)[0]
        ax.scatter(fell[rows], speeds[rows, fell[rows]], marker="x", color=COLORS["fails"], zorder=5,
                   label="fall", gid="falls")
    ax.set_xlim(0, steps)
    ax.set_ylim(0, config.speed_max)
    ax.set_xlabel("step k")
    ax.set_ylabel(f"mid-stance speed $\\omega_k$ ({SPEED})")
    ax.set_title(f"{_label(table)}: Monte Carlo (seed {seed}), {int((fell >= 0).sum())} falls", fontsize=9)
    _legend_outside(ax)
    return fig


def _front_points(c, source):
    """(steps, widths) of a controller's front and (steps, widths) of its certified tables
    (the points `design --certify-front` certified: certified_goal_set / certified_width)."""
    name, pts = _require(c, "name", source), _require(c, "front", f"{source}: {c.get('name', 'controller')}")
    steps = [_require(p, "max_steps", f"{source}: {name}.front") for p in pts]
    widths = [_require(p, "width", f"{source}: {name}.front") for p in pts]
    cert = [(p["certified_max_steps"], p.get("certified_width") or p["certified_goal_set"][1] - p["certified_goal_set"][0])
            for p in pts if p.get("certified_goal_set") is not None and p.get("certified_max_steps") is not None]
    return name, (steps, widths), cert


@_styled
def front(report, source="report"):
    """The width-steps trade-off front of each designed controller (design's report.json),
    the tables certified along it (``design --certify-front``), the exported controller and
    the proved lower bound on the width of any goal set."""
    if isinstance(report, (str, os.PathLike)):
        source, report = os.fspath(report), _read_json(report)
    controllers = _require(report, "controllers", source)
    fig, (ax,) = _figure(1, height=4.0, width=8.0)
    handles = []
    for k, c in enumerate(controllers):
        name, (steps, widths), cert = _front_points(c, source)
        color = SERIES[k % len(SERIES)]
        ax.plot(steps, widths, "-o", ms=4, color=color, gid=f"front:{name}", zorder=2)
        handles.append(Line2D([], [], color=color, marker="o", ms=4, label=name))
        if cert:
            ax.plot([s for s, _ in cert], [w for _, w in cert], "s", mfc="none", ms=8, mew=1.2, color=color,
                    gid=f"certified:{name}", zorder=3)
        if c.get("width") is not None and c.get("max_steps_to_goal") is not None:
            # Later stars smaller and on top: stars at one point stay visible as rings.
            ax.plot([c["max_steps_to_goal"]], [c["width"]], "*", ms=max(6.0, 15.0 - 3.5 * k), color=color, mec="k",
                    mew=0.6, gid=f"exported:{name}", zorder=4 + k)
        if c.get("width_lower_bound") is not None:
            ax.axhline(c["width_lower_bound"], color=color, ls="--", lw=1.0, gid=f"bound:{name}", zorder=1)
    kinds = [Line2D([], [], color="0.3", marker="o", ms=4, label="front (design engine)"),
             Line2D([], [], color="0.3", marker="s", mfc="none", ls="none", ms=8, label="certified table"),
             Line2D([], [], color="0.3", marker="*", mec="k", ls="none", ms=11, label="exported (certified)"),
             Line2D([], [], color="0.3", ls="--", label="proved width lower bound")]
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("worst-case steps to the goal set")
    ax.set_ylabel(f"goal set width ({SPEED})")
    ax.set_ylim(bottom=0)
    ax.set_title("width-steps front (dashed: no controller holds a narrower goal set)")
    _legend_outside(ax, handles=handles + kinds)
    return fig


def _family_matrix(family, source):
    if _require(family, "format", source) != "ipwalk-family":
        raise ipwalk.InputError(f"{source}: key 'format' must be 'ipwalk-family', got {family['format']!r}")
    members = _require(family, "members", source)
    steps = _require(_require(family, "switching", source), "steps", source + ": switching")
    targets = [float(_require(m, "target", f"{source}: members[{i}]")) for i, m in enumerate(members)]
    certified = [m.get("certified", True) is not False for m in members]
    n = len(members)
    if n == 0 or len(steps) != n or any(not isinstance(r, list) or len(r) != n for r in steps):
        raise ipwalk.InputError(f"{source}: key 'switching.steps' must be a {n} x {n} matrix (one row and "
                                "column per member)")
    for i, row in enumerate(steps):
        for j, v in enumerate(row):
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0):
                raise ipwalk.InputError(f"{source}: switching.steps[{i}][{j}] must be a whole number >= 0 or "
                                        f"null, got {v!r}")
    return targets, certified, steps


@_styled
def switching(family, source="family"):
    """Heat map of a family's switching matrix: steps[i][j] = proved worst-case steps from
    member i's goal set into member j's under member j's controller; 'never' cells hatched."""
    if isinstance(family, (str, os.PathLike)):
        source, family = os.fspath(family), _read_json(family)
    targets, certified, steps = _family_matrix(family, source)
    n = len(targets)
    values = np.array([[np.nan if v is None else v for v in row] for row in steps], dtype=float)
    fig, (ax,) = _figure(1, height=5.6 if n > 4 else 4.4, sharex=False)
    size = 8 if n <= 16 else max(4.5, 8 * 16 / n)
    finite = values[np.isfinite(values)]
    top = int(max(1, finite.max() if finite.size else 1))  # one colour per step count
    image = ax.imshow(values, cmap=matplotlib.colormaps["viridis_r"].resampled(top + 1), vmin=-0.5, vmax=top + 0.5,
                      gid="steps")
    ax.set_facecolor("#e0e0e0")
    for i in range(n):
        for j in range(n):
            if np.isfinite(values[i, j]):
                ax.text(j, i, f"{int(values[i, j])}", ha="center", va="center", fontsize=size, gid="cell_text",
                        color="white" if values[i, j] > 0.6 * top else "black")
            else:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="///",
                                                          edgecolor="#888888", lw=0, gid="never"))
                ax.text(j, i, "never", ha="center", va="center", fontsize=size - 1, color="#b2182b", gid="cell_text")
    labels = [f"{t:.3f}" + ("" if ok else "*") for t, ok in zip(targets, certified)]
    ax.set_xticks(range(n), labels, rotation=45 if n > 6 else 0)
    ax.set_yticks(range(n), labels)
    ax.grid(False)
    ax.set_xlabel(f"switched to the member with target ({SPEED})")
    ax.set_ylabel(f"from the goal set of target ({SPEED})")
    bar = fig.colorbar(image, ax=ax, shrink=0.85, ticks=MaxNLocator(integer=True, steps=[1, 2, 5, 10]))
    bar.set_label("proved worst-case steps into its goal set")
    handles = []
    if not np.isfinite(values).all():  # only when a cell is hatched
        handles.append(Patch(facecolor="#e0e0e0", hatch="///", edgecolor="#888888", label="never (not proved)"))
    if not all(certified):
        handles.append(Patch(color="none", label="* member not certified"))
    if handles:
        ax.legend(handles=handles, ncol=len(handles), loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8)
    ax.set_title(f"switching between the {n} members of a family")
    return fig


def _bounds(points, key, source):
    """(scales, lower, estimate, upper) of a summary quantity; None (infinite) as inf."""
    rows = []
    for k, p in enumerate(points):
        b = _require(_require(p, "summary", f"{source}: points[{k}]"), key, f"{source}: points[{k}].summary")
        rows.append([float(_require(p, "scale", f"{source}: points[{k}]"))] +
                    [np.inf if b.get(e) is None else float(b[e]) for e in ("lower", "estimate", "upper")])
    return np.array(rows).T if rows else np.zeros((4, 0))


def _log_limits(curves):
    """(bottom, top) of the log axis of the mean steps to a fall: whole decades around the
    finite values, the top one decade above the largest (an infinite bound is drawn there)."""
    finite = [v for values in curves for v in values if np.isfinite(v) and v > 0]
    if not finite:
        return 1.0, 1e3
    return 10.0 ** np.floor(np.log10(min(finite))), 10.0 ** (np.ceil(np.log10(max(finite))) + 1)


@_styled
def robustness(report, source="robustness"):
    """Fall-rate bounds against the scale S of the disturbance box (``ipwalk robustness
    --json``): the proved band and the estimate of the mean steps to a fall and of the
    probability of falling within 1000 steps, per table, and the largest scale at which
    a controller is still certified per target. An infinite mean (no fall proved possible)
    is drawn at the top edge of the axis, marked with a triangle."""
    if isinstance(report, (str, os.PathLike)):
        source, report = os.fspath(report), _read_json(report)
    curves = _require(report, "tables", source)
    fig, (top, bottom) = _figure(2, height=5.6, width=8.4)
    means = [(c, _bounds(_require(c, "points", f"{source}: tables[{k}]"), "mean_steps_to_fall",
                         f"{source}: {c.get('table')}")) for k, c in enumerate(curves)]
    floor, ceiling = _log_limits([b for _, (_, lo, est, hi) in means for b in (lo, est, hi)])
    for k, (c, (s, lo, est, hi)) in enumerate(means):
        name, color = str(_require(c, "table", f"{source}: tables[{k}]")), SERIES[k % len(SERIES)]
        label = os.path.basename(name)
        top.fill_between(s, np.minimum(lo, ceiling), np.minimum(hi, ceiling), color=color, alpha=0.25,
                         label=f"{label}: proved bounds", gid=f"band:{label}")
        top.plot(s, np.minimum(est, ceiling), "-o", ms=3, color=color, label=f"{label}: estimate", gid=f"estimate:{label}")
        infinite = ~np.isfinite(hi)
        if infinite.any():
            top.plot(s[infinite], np.full(infinite.sum(), ceiling), "^", ms=6, color=color, clip_on=False,
                     label=f"{label}: upper bound infinite", gid=f"infinite:{label}")
        s, lo, est, hi = _bounds(c["points"], "fall_within_1000_steps", f"{source}: {name}")
        bottom.fill_between(s, lo, hi, color=color, alpha=0.25, gid=f"band1000:{label}")
        bottom.plot(s, est, "-o", ms=3, color=color, gid=f"estimate1000:{label}")
    for c in report.get("largest_certified_scale") or []:
        if c.get("scale") is not None:
            for ax in (top, bottom):
                ax.axvline(c["scale"], color=COLORS["bound"], ls="--", lw=0.9, gid="certified_scale")
            # Inside the axes, under its top edge: clear of the title.
            top.text(c["scale"], 0.97, f" {c['target']:.2f}", transform=top.get_xaxis_transform(), ha="left",
                     va="top", fontsize=7.5, gid="certified_scale_label")
    top.set_yscale("log")
    top.set_ylim(floor, ceiling)
    top.set_ylabel("mean steps to a fall")
    top.set_title("fall rate against the disturbance scale (dashed: largest certified scale per target, rad/s)")
    _legend_outside(top)
    bottom.set_ylabel("P(fall within 1000 steps)")
    bottom.set_ylim(-0.02, 1.02)
    bottom.set_xlabel("scale S of the disturbance box D (every half-width times S)")
    return fig


def _parser():
    parser = argparse.ArgumentParser(
        prog="ipwalk plot", description="Draws one figure; the format follows --out (.png, .svg, .pdf).")
    kinds = parser.add_subparsers(dest="kind", metavar="KIND", required=True,
                                  help="one of: " + ", ".join(KINDS))
    def kind(name, text, config=True, table=True):
        p = kinds.add_parser(name, help=text, description=text)
        if config:
            p.add_argument("config", help="parameter file (YAML)")
        if table:
            p.add_argument("table", help="controller table (.csv, .json, .mat)")
            p.add_argument("--target", type=float, help="target speed, rad/s (default: the one a design .json carries)")
        p.add_argument("--out", required=True, help="output figure: .png, .svg or .pdf")
        return p
    p = kind("tables", "push-off and step angle tables (paper Fig. 3, 4)", table=False)
    p.add_argument("tables", nargs="+", metavar="TABLE", help="one or more tables (.csv, .json, .mat)")
    p.add_argument("--label", action="append", help="legend label per table (repeat)")
    for name, text in (("returnmap", "one-step return map with the certified envelope (paper Fig. 5)"),
                       ("verdict", "the verifier's verdict along the speed axis, counterexamples marked")):
        kind(name, text).add_argument("--cells", type=int, help="true-speed cells (default: the config's)")
    p = kind("trajectories", "Monte Carlo trajectories with the goal set")
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--seed", type=int, default=1)
    kind("front", "width-steps front with the proved lower bound", config=False, table=False).add_argument(
        "report", help="design's report.json")
    kind("switching", "heat map of a family's switching matrix", config=False, table=False).add_argument(
        "family", help="family.json")
    kind("robustness", "fall-rate bounds against the disturbance scale", config=False, table=False).add_argument(
        "report", help="the --json of ipwalk robustness")
    return parser


def _draw(a):
    if a.kind == "tables":
        if a.label and len(a.label) != len(a.tables):
            raise ipwalk.InputError(f"--label given {len(a.label)} times for {len(a.tables)} tables")
        return tables(a.config, a.tables, labels=a.label)
    if a.kind in ("returnmap", "verdict"):
        return globals()[a.kind](a.config, a.table, target=a.target, cells=a.cells)
    if a.kind == "trajectories":
        if a.runs < 1 or a.steps < 1:
            raise ipwalk.InputError(f"trajectories: --runs and --steps must be positive, got {a.runs}, {a.steps}")
        return trajectories(a.config, a.table, target=a.target, runs=a.runs, steps=a.steps, seed=a.seed)
    if a.kind == "front":
        return front(a.report)
    if a.kind == "robustness":
        return robustness(a.report)
    return switching(a.family)


def _check_inputs(a):
    for key in ("config", "table", "report", "family"):
        path = getattr(a, key, None)
        if path is not None and not os.path.isfile(path):
            raise ipwalk.InputError(f"{path}: no such file ({key})")
    for path in getattr(a, "tables", None) or []:
        if not os.path.isfile(path):
            raise ipwalk.InputError(f"{path}: no such file (table)")
    if os.path.splitext(a.out)[1].lower() not in FORMATS:
        raise ipwalk.InputError(f"--out {a.out}: unknown figure format (use .png, .svg or .pdf)")


def main(argv=None):
    """`ipwalk plot KIND ...`: 0 on success, 2 on bad input (message names the file/key/value)."""
    args = _parser().parse_args(argv)  # usage errors: argparse exits 2
    try:
        _check_inputs(args)
        save(_draw(args), args.out)
    except (ipwalk.InputError, OSError) as e:
        print(f"ipwalk plot: error: {e}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - a bug, not bad input: one line, no traceback dump
        print(f"ipwalk plot: internal error: {type(e).__name__}: {e}", file=sys.stderr)
        return 3
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
