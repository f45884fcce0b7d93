"""ipwalk: certified robust speed controllers for inverted-pendulum walking.

A thin Python layer over the C++ library (module ``ipwalk._ipwalk``). Every
report is the same data as the CLI's JSON, as dicts and lists. Tables may be
given as a file path (``.csv``, ``.json``, ``.mat``), a :class:`Table`, or a
dict with ``omega``, ``p``, ``phi``. SI units: rad/s, kg m/s, rad, m.

From the build folder::

    PYTHONPATH=build/python python3 -c "import ipwalk; print(ipwalk.load_config('grids/ranger-paper.yaml'))"
"""
import json as _json
import os as _os

import numpy as _np

from ._ipwalk import (FAILURE_MODES, Config, InputError, Table, config_from_dict, load_config, read_table,
                      table_from_dict, table_to_c_header, table_to_csv)
from . import _ipwalk

__all__ = ["FAILURE_MODES", "Config", "InputError", "Table", "config_from_dict", "load_config", "read_table",
           "table_from_dict", "write_table", "step", "closed_loop_step", "verify", "simulate", "paper_check",
           "design", "limits", "nlp", "compare", "as_table", "table_target"]


def _config(config):
    """A Config from a Config, a YAML path or a dict."""
    if isinstance(config, Config):
        return config
    if isinstance(config, (str, _os.PathLike)):
        return load_config(_os.fspath(config))
    if isinstance(config, dict):
        return config_from_dict(config)
    raise InputError(f"config: expected a Config, a YAML file name or a dict, got {type(config).__name__}")


def table_target(path):
    """The target speed (rad/s) a design's exported .json table carries, or None."""
    path = _os.fspath(path)
    if not path.endswith(".json"):
        return None
    try:
        with open(path) as f:
            value = _json.load(f)
    except (OSError, ValueError):
        return None  # read_table gives the error naming the file
    target = value.get("target") if isinstance(value, dict) else None
    return float(target) if isinstance(target, (int, float)) and not isinstance(target, bool) else None


def as_table(table, config=None, target=None):
    """A Table from a Table, a dict or a file (checked against the config's limits, as the CLI does)."""
    if isinstance(table, Table):
        result, source = table, "table"
    elif isinstance(table, dict):
        result, source = table_from_dict(table), "<dict>"
    elif isinstance(table, (str, _os.PathLike)):
        source = _os.fspath(table)
        result = read_table(source, target)
    else:
        raise InputError(f"table: expected a Table, a file name or a dict, got {type(table).__name__}")
    if config is not None:
        result.check_limits(_config(config), source)
    return result


def _resolve_target(table, target):
    if target is None and isinstance(table, (str, _os.PathLike)):
        target = table_target(table)
    if target is None:
        name = _os.fspath(table) if isinstance(table, (str, _os.PathLike)) else "table"
        raise InputError(f"{name}: a target speed is required (--target W, or target=W; the table does not carry one)")
    return float(target)


def write_table(table, path, target=None, comment=""):
    """Writes a table by extension: .csv, .json, .h (C99 header) or .mat (needs `target`)."""
    table = as_table(table)
    path = _os.fspath(path)
    ext = _os.path.splitext(path)[1]
    if ext == ".csv":
        _ipwalk.write_text(path, table_to_csv(table))
    elif ext == ".json":
        _ipwalk.write_text(path, _json.dumps(table.to_dict(), indent=2) + "\n")
    elif ext == ".h":
        symbol = "".join(c if c.isalnum() else "_" for c in _os.path.splitext(_os.path.basename(path))[0])
        _ipwalk.write_text(path, table_to_c_header(table, symbol, comment or symbol))
    elif ext == ".mat":
        if target is None:
            raise InputError(f"{path}: a .mat table needs a target")
        _ipwalk.write_mat(path, table, float(target))
    else:
        raise InputError(f"{path}: unknown table format '{ext}' (use .csv, .json, .h or .mat)")


def step(config, omega, p, phi, l=None):
    """The step map of MODEL.md §1, vectorised (numpy broadcasting).

    omega: true mid-stance speed (rad/s); p: applied push-off (kg m/s); phi:
    applied step angle (rad); l: true leg length (m, default the config's).
    Returns a dict of arrays: omega_minus, omega_plus, omega_next, margins
    (shape + (4,), in FAILURE_MODES order, positive = safe) and mode (the
    first failing mode's name, None where the step is fall-free); scalars for
    scalar inputs. Replaying a verifier counterexample ``c``:
    ``step(cfg, c["omega"], c["p"], c["phi"], c["l"])["mode"]``.
    """
    config = _config(config)
    if l is None:
        l = config.leg_length
    arrays = _np.broadcast_arrays(*(_np.asarray(x, dtype=float) for x in (omega, p, phi, l)))
    shape = arrays[0].shape
    flat = [_np.ascontiguousarray(a).ravel() for a in arrays]
    out = _ipwalk._step(config, *flat)
    index = out.pop("mode_index")
    names = _np.array([None] + list(FAILURE_MODES), dtype=object)
    result = {k: v.reshape(shape + v.shape[1:]) for k, v in out.items()}
    result["mode"] = names[index + 1].reshape(shape)
    if shape == ():
        result = {k: (v.item() if k != "margins" else v) for k, v in result.items()}
    return result


def closed_loop_step(config, table, omega, dl=0.0, dp=0.0, dphi=0.0, domega=0.0):
    """One closed-loop step: the table evaluated at the measured speed omega + domega,
    commands plus (dp, dphi), true leg length l + dl; same result as step()."""
    config = _config(config)
    table = as_table(table, config)
    omega, dl, dp, dphi, domega = _np.broadcast_arrays(*(_np.asarray(x, dtype=float) for x in (omega, dl, dp, dphi, domega)))
    p, phi = table.at(_np.ascontiguousarray(omega + domega).ravel())
    return step(config, omega, p.reshape(omega.shape) + dp, phi.reshape(omega.shape) + dphi, config.leg_length + dl)


def verify(config, table, target=None, cells=None, seed=1, threads=0):
    """Certifies a table or refutes it (``ipwalk verify --json``): certified, goal_set,
    viable_set, max_steps_to_goal, counterexamples, and per true-speed cell its
    status and certified next-speed enclosure. `target` may be left out for a
    design's .json file."""
    config = _config(config)
    target = _resolve_target(table, target)
    return _ipwalk.verify(config, as_table(table, config, target), target, cells, seed, threads)


def simulate(config, table, runs=1000, steps=1000, seed=1, threads=0, target=None):
    """The paper's Monte Carlo test (``ipwalk simulate --json``)."""
    config = _config(config)
    return _ipwalk.simulate(config, as_table(table, config, target), runs, steps, seed, threads)


def paper_check(config, table, target=None):
    """The paper's sampling check of the grid points, not a proof (``ipwalk paper-check --json``)."""
    config = _config(config)
    target = _resolve_target(table, target)
    return _ipwalk.paper_check(config, as_table(table, config, target), target)


def design(config, targets=(), max_steps=3, max_nodes=None, certify_front=False, steps_bound=False, threads=0):
    """``ipwalk design``: {"report": report.json, "exports": [each exported <name>.json]}.
    max_steps=None: the narrowest goal set with any finite worst-case step count;
    steps_bound=True: also the proved bound for each design's worst-case steps (``--steps-bound``)."""
    return _ipwalk.design(_config(config), list(targets), max_steps, max_nodes, certify_front, steps_bound, threads)


def limits(config, targets=(), steps=0, threads=0):
    """Proved lower / certified upper bounds on the goal set per target (``ipwalk limits --json``);
    steps=K: also the bound of goal sets entered within K worst-case steps (``--steps K``)."""
    return _ipwalk.limits(_config(config), list(targets), steps, threads)


def markov(config, table, target=None, bins=2000, scale=1.0, distribution="paper", threads=0):
    """Proved lower / upper bounds and an estimate of the expected steps to a fall, the
    fall probability within 1000 steps, the falls per step and the steps to the goal set,
    from an interval Markov chain (``ipwalk markov --json``). Without a target (none given,
    none carried by the table) there is no goal set and no steps to it."""
    config = _config(config)
    if target is None and isinstance(table, (str, _os.PathLike)):
        target = table_target(table)
    return _ipwalk.markov(config, as_table(table, config, target), target, bins, scale, distribution, threads)


def robustness(config, tables, scales=(), bins=500, distribution="paper", targets=()):
    """markov's summary against the scale of D for each table (a list of paths, Tables
    or dicts), and the largest certified scale per target (``ipwalk robustness --json``)."""
    config = _config(config)
    labelled = [(_os.fspath(t) if isinstance(t, (str, _os.PathLike)) else "table %d" % k, as_table(t, config))
                for k, t in enumerate(tables)]
    return _ipwalk.robustness(config, labelled, list(scales), bins, distribution, list(targets))


def nlp(config, points=None, processes=0):
    """The paper's NLP design, one table per target (``ipwalk nlp``'s report.json)."""
    return _ipwalk.nlp(_config(config), points, processes)


def compare(config, table=None, runs=1000, steps=1000, seed=1, threads=0):
    """The design engine vs the NLP (vs a table file) on the same measure (``ipwalk compare --json``)."""
    return _ipwalk.compare(_config(config), _os.fspath(table) if table is not None else "", runs, steps, seed, threads)
