"""ipwalk: certified robust speed controllers for inverted-pendulum walking.

A thin Python layer over the C++ library (module ``ipwalk._ipwalk``). Every
report is the same data as the CLI's JSON, as dicts and lists. A table may be
given as a file path (``.csv``, ``.json``, ``.mat``), a :class:`Table`, a dict
with ``omega``, ``p``, ``phi`` (lists or numpy arrays), a dict that holds one
under ``"table"`` (what :func:`design` exports, with its ``"target"``), or an
array / list of rows ``(omega, p, phi)`` as in a CSV file. Configs may be a
YAML path, a :class:`Config` or a dict. Bad input raises :class:`InputError`
with the CLI's one-line message. SI units: rad/s, kg m/s, rad, m.

Installed with ``pip install .`` (see docs/python.md), or from the build folder::

    PYTHONPATH=build/python python3 -c "import ipwalk; print(ipwalk.load_config('grids/ranger-paper.yaml'))"
"""
import json as _json
import os as _os
import warnings as _warnings

import numpy as _np

from ._ipwalk import (FAILURE_MODES, Config, InputError, Table, __version__, read_table, table_to_c_header,
                      table_to_csv)
from . import _ipwalk

__all__ = ["__version__", "FAILURE_MODES", "Config", "InputError", "Table", "config_from_dict", "load_config",
           "read_table", "table_from_dict", "write_table", "step", "closed_loop_step", "verify", "simulate",
           "paper_check", "design", "limits", "family", "markov", "robustness", "nlp", "compare", "as_table",
           "table_target"]


def _plain(value):
    """`value` with numpy arrays and scalars as lists and Python numbers (what JSON can hold)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, _np.ndarray):
        return value.tolist()
    if isinstance(value, _np.generic):
        return value.item()
    return value


def _warned(config):
    """The config, after a UserWarning per implausible value (as the CLI warns on stderr)."""
    for message in config.warnings:
        _warnings.warn(f"{config.source}: {message}", UserWarning, stacklevel=3)
    return config


def load_config(path):
    """Reads and validates a YAML parameter file (docs/config.md); raises InputError naming the
    file, key and value, and warns (UserWarning) about implausible values."""
    return _warned(_ipwalk.load_config(_os.fspath(path)))


def config_from_dict(values, source="<dict>"):
    """A Config from a dict with the keys of the YAML file (name, walker, limits, disturbance,
    targets, ...; docs/config.md); numpy numbers and arrays are accepted. Warns like load_config."""
    if not isinstance(values, dict):
        raise InputError(f"{source}: a config must be a dict, got {type(values).__name__}")
    return _warned(_ipwalk.config_from_dict(_plain(values), source))


def table_from_dict(values, source="<dict>"):
    """A Table from {"omega", "p", "phi"} (lists or numpy arrays), or a dict holding one
    under "table" (an exported design, as design() returns it)."""
    if not isinstance(values, dict):
        raise InputError(f"{source}: a table must be a dict, got {type(values).__name__}")
    return _ipwalk.table_from_dict(_plain(values), source)


def _table_from_rows(rows, source="<array>"):
    """A Table from rows (omega, p, phi), as a CSV file holds them (shape (n, 3))."""
    try:
        array = _np.asarray(rows, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{source}: a table must be rows of three numbers (omega, p, phi): {e}") from None
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{source}: a table array must have shape (n, 3), rows (omega, p, phi); got shape "
                         f"{array.shape}")
    return Table(array[:, 0], array[:, 1], array[:, 2])


def _config(config):
    """A Config from a Config, a YAML path or a dict."""
    if isinstance(config, Config):
        return config
    if isinstance(config, (str, _os.PathLike)):
        return load_config(_os.fspath(config))
    if isinstance(config, dict):
        return config_from_dict(config)
    raise InputError(f"config: expected a Config, a YAML file name or a dict, got {type(config).__name__}")


def _number(value):
    return float(value) if isinstance(value, (int, float, _np.number)) and not isinstance(value, bool) else None


def table_target(table):
    """The target speed (rad/s) a table carries, or None: the "target" of a design's exported
    .json file, or of the dict design() returns in its "exports"."""
    if isinstance(table, dict):
        return _number(table.get("target"))
    if not isinstance(table, (str, _os.PathLike)):
        return None
    path = _os.fspath(table)
    if not path.endswith(".json"):
        return None
    try:
        with open(path) as f:
            value = _json.load(f)
    except (OSError, ValueError):
        return None  # read_table gives the error naming the file
    return _number(value.get("target")) if isinstance(value, dict) else None


def as_table(table, config=None, target=None):
    """A Table from a Table, a dict, an (n, 3) array or list of rows, or a file (checked
    against the config's limits, as the CLI does)."""
    if isinstance(table, Table):
        result, source = table, "table"
    elif isinstance(table, dict):
        result, source = table_from_dict(table), "<dict>"
    elif isinstance(table, (str, _os.PathLike)):
        source = _os.fspath(table)
        result = read_table(source, target)
    elif isinstance(table, (list, tuple, _np.ndarray)):
        result, source = _table_from_rows(table), "<array>"
    else:
        raise InputError(f"table: expected a Table, a file name, a dict or an (n, 3) array, got "
                         f"{type(table).__name__}")
    if config is not None:
        result.check_limits(_config(config), source)
    return result


def _resolve_target(table, target):
    if target is None:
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
    """The step map of docs/model.md ("One step", eqs. 1-6), vectorised (numpy broadcasting).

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
    """The paper's Monte Carlo test (``ipwalk simulate --json``): `runs` walks of `steps`
    steps each from uniform start speeds, random errors in D; falls by mode and the final
    speeds. `target` only picks the column of a .mat table."""
    config = _config(config)
    return _ipwalk.simulate(config, as_table(table, config, target), runs, steps, seed, threads)


def paper_check(config, table, target=None):
    """The paper's sampling check of the grid points, not a proof (``ipwalk paper-check --json``)."""
    config = _config(config)
    target = _resolve_target(table, target)
    return _ipwalk.paper_check(config, as_table(table, config, target), target)


def design(config, targets=(), max_steps=3, max_nodes=None, certify_front=False, steps_bound=False, threads=0,
           objective="radius", safe_scale="auto", max_slope_push_off=None, max_slope_step_angle=None):
    """``ipwalk design``: {"report": report.json, "exports": [each exported <name>.json]}.
    max_steps=None: the smallest goal set with any finite worst-case step count;
    steps_bound=True: also the proved width bound for each design's worst-case steps (``--steps-bound``);
    objective: "radius" (about the target, the default) or "width" (``--objective``);
    safe_scale: "auto" or a number S >= 1, the table also proved fall-free under S x D (``--safe-scale``);
    max_slope_push_off (kg m/s per rad/s), max_slope_step_angle (rad per rad/s): slope limits
    (``--max-slope-push-off``, ``--max-slope-step-angle``; None: none). docs/controllers.md."""
    if isinstance(safe_scale, str):
        if safe_scale != "auto":
            raise InputError(f"design: safe_scale must be 'auto' or a number >= 1, got {safe_scale!r}")
        safe_scale = None
    return _ipwalk.design(_config(config), list(targets), max_steps, max_nodes, certify_front, steps_bound, threads,
                          objective, safe_scale, max_slope_push_off, max_slope_step_angle)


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
    if target is None:
        target = table_target(table)
    return _ipwalk.markov(config, as_table(table, config, target), target, bins, scale, distribution, threads)


def robustness(config, tables, scales=(), bins=500, distribution="paper", targets=()):
    """markov's summary against the scale of D for each table (a list of paths, Tables
    or dicts), and the largest certified scale per target (``ipwalk robustness --json``)."""
    config = _config(config)
    labelled = [(_os.fspath(t) if isinstance(t, (str, _os.PathLike)) else "table %d" % k, as_table(t, config))
                for k, t in enumerate(tables)]
    return _ipwalk.robustness(config, labelled, list(scales), bins, distribution, list(targets))


def family(config, targets, max_steps=3, threads=0):
    """``ipwalk family``: certified controllers for several targets on one grid of measured
    speeds and the proved switching matrix; the dict of family.json. `targets`: a list of
    speeds (rad/s) or the text "LO:HI:N"; max_steps=None: the narrowest goal sets with any
    finite worst-case step count."""
    config = _config(config)
    if isinstance(targets, str):
        return _ipwalk.family(config, [], targets, max_steps, threads)
    return _ipwalk.family(config, [float(t) for t in _np.atleast_1d(targets)], "", max_steps, threads)


def nlp(config, points=None, processes=0):
    """The paper's NLP design, one table per target (``ipwalk nlp``'s report.json)."""
    return _ipwalk.nlp(_config(config), points, processes)


def compare(config, table=None, runs=1000, steps=1000, seed=1, threads=0):
    """The design engine vs the NLP (vs a table file) on the same measure (``ipwalk compare --json``)."""
    return _ipwalk.compare(_config(config), _os.fspath(table) if table is not None else "", runs, steps, seed, threads)
