"""softshear from Python: the same engine and protocols as the CLI (same bits for the same
config), run with the GIL released; Ctrl-C checkpoints the run and raises KeyboardInterrupt,
and calling the same function again resumes it.

    import softshear
    cfg = softshear.Config.from_file("examples/quick.toml", shear__rate=1e-3)
    result = softshear.run(cfg, out="out/quick")
    result.summary["steady_state"]["chi_sigma"]
    result.timeseries["sigma_el"]          # numpy array (a DataFrame with pandas installed)
    result.final["positions"]              # (N, 3) numpy array, particle-id order

    sim = softshear.Simulation(cfg)        # step by step, no files
    sim.relax()
    sim.shear(10_000)
    sim.observables()["sigma_i"]           # per-particle stress, numpy array
"""

from __future__ import annotations

import csv
import gzip
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np

from . import _softshear

__all__ = [
    "Config",
    "Result",
    "SweepResult",
    "Simulation",
    "run",
    "aqs",
    "jamming_point",
    "flow_curve",
    "sweep",
    "load",
    "load_sweep",
]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ValueError(f"cannot write {v!r} as a config value")


def _overrides(values: Mapping[str, Any]) -> list:
    # Keyword form: shear__rate=1e-3 is the key shear.rate.
    return [f"{k.replace('__', '.')}={_toml_value(v)}" for k, v in values.items()]


class Config:
    """A validated config: the CLI's keys, defaults and checks (a bad key or value raises
    ValueError with the CLI's one-line message)."""

    def __init__(self, toml: str = "", overrides: Optional[Mapping[str, Any]] = None, **kw: Any):
        values = dict(overrides or {})
        values.update(kw)
        self.toml = _softshear.resolve(toml, _overrides(values))

    @classmethod
    def from_file(cls, path: Union[str, os.PathLike], **kw: Any) -> "Config":
        with open(path) as f:
            return cls(f.read(), **kw)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Config":
        """From {"section": {"key": value}} or {"section.key": value}."""
        flat: Dict[str, Any] = {}
        for k, v in d.items():
            if isinstance(v, Mapping):
                flat.update({f"{k}.{kk}": vv for kk, vv in v.items()})
            else:
                flat[k] = v
        return cls("", flat)

    def with_(self, **kw: Any) -> "Config":
        """A copy with overrides (keyword form section__key=value)."""
        return Config(self.toml, kw)

    def to_dict(self) -> Dict[str, Any]:
        return json.loads(_softshear.config_json(self.toml))

    def __repr__(self) -> str:
        return f"Config({self.to_dict()!r})"


@dataclass
class Result:
    """A run directory: finished (`summary` is the summary.json dict) or stopped at a
    checkpoint (`summary` is None, `checkpointed` is True)."""

    dir: str
    summary: Optional[Dict[str, Any]]
    timeseries: Any = field(repr=False)

    @property
    def finished(self) -> bool:
        return self.summary is not None

    @property
    def checkpointed(self) -> bool:
        return os.path.exists(os.path.join(self.dir, "checkpoint.json"))

    @property
    def config(self) -> Config:
        """The config the run recorded (config.toml)."""
        return Config.from_file(os.path.join(self.dir, "config.toml"))

    @property
    def final(self) -> Optional[Dict[str, Any]]:
        """The last configuration: final.xyz of a finished run, the checkpoint's state of a
        stopped one, as numpy arrays in particle-id order (positions wrapped into the box,
        velocities peculiar, radii) with box_length, offset, strain and step."""
        f = os.path.join(self.dir, "final.xyz")
        if os.path.exists(f):
            return _softshear.read_xyz(f)[0]
        ck = os.path.join(self.dir, "checkpoint.json")
        if os.path.exists(ck):
            return _softshear.read_checkpoint(ck)
        return None

    @property
    def velocity_correlation(self) -> Any:
        """velocity_correlation.csv (C(r), full and transverse) when the run sampled it."""
        p = os.path.join(self.dir, "velocity_correlation.csv")
        return _frame(_read_table(p)) if os.path.exists(p) else None

    def frames(self) -> List[Dict[str, Any]]:
        """The trajectory: trajectory.xyz as a list of frames like `final`, each with
        sigma_i and z_i; trajectory.gsd through the `gsd` package (gsd.hoomd frames)."""
        xyz = os.path.join(self.dir, "trajectory.xyz")
        if os.path.exists(xyz):
            return _softshear.read_xyz(xyz)
        g = os.path.join(self.dir, "trajectory.gsd")
        if os.path.exists(g):
            try:
                import gsd.hoomd
            except ImportError as e:
                raise ImportError(f"{g} is GSD: pip install gsd to read it") from e
            with gsd.hoomd.open(g, "r") as t:
                return list(t)
        return []


def _read_table(path: str) -> Dict[str, np.ndarray]:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    data = {c: [] for c in cols}
    for r in rows[1:]:
        for c, x in zip(cols, r):
            data[c].append(x)
    out = {}
    for c, v in data.items():
        try:
            out[c] = np.array([float(x) for x in v], dtype=float)
        except ValueError:
            out[c] = np.array(v, dtype=object)  # a text column (task names, parameters)
    return out


def _frame(table: Dict[str, np.ndarray]) -> Any:
    try:
        import pandas as pd
    except ImportError:
        return table
    return pd.DataFrame(table)


def load(dir: Union[str, os.PathLike]) -> Result:
    """A run directory (shear, AQS, flow curve or jamming point; finished or checkpointed)
    as a Result: `summary` (dict, None until finished), `timeseries` (a pandas DataFrame
    when pandas is installed, else a dict of numpy arrays: timeseries.csv, its .gz form,
    aqs.csv, flow_curve.csv or the jamming point's phi_gamma.csv), `final`, `frames()` and
    `velocity_correlation`."""
    d = os.fspath(dir)
    if not os.path.isdir(d):
        raise FileNotFoundError(f"{d}: no such run directory")
    summary = None
    s = os.path.join(d, "summary.json")
    if os.path.exists(s):
        with open(s) as f:
            summary = json.load(f)
    for name in _softshear.series_tables():
        p = os.path.join(d, name)
        if os.path.exists(p):
            return Result(d, summary, _frame(_read_table(p)))
    return Result(d, summary, None)


@dataclass
class SweepResult:
    """A sweep directory: its task table and, once collected, the ensemble tables of
    `softshear sweep collect` (collect/ensemble.csv, widom.csv, pdf.csv), each a pandas
    DataFrame when pandas is installed, else a dict of numpy arrays."""

    dir: str
    tasks: Any = field(repr=False)
    ensemble: Any = field(repr=False)
    widom: Any = field(repr=False)
    pdf: Any = field(repr=False)

    def task(self, name: str) -> Result:
        """One task's run directory."""
        return load(os.path.join(self.dir, "tasks", name))


def load_sweep(dir: Union[str, os.PathLike]) -> SweepResult:
    d = os.fspath(dir)
    with open(os.path.join(d, "tasks.json")) as f:
        table = json.load(f)
    tasks: Dict[str, list] = {"id": [], "name": [], "done": []}
    keys = sorted({k for t in table["tasks"] for k, _ in t["params"]})
    for k in keys:
        tasks[k] = []
    for t in table["tasks"]:
        tasks["id"].append(t["id"])
        tasks["name"].append(t["name"])
        tasks["done"].append(os.path.exists(os.path.join(d, "tasks", t["name"], "summary.json")))
        params = dict(t["params"])
        for k in keys:
            v = params.get(k)
            try:
                tasks[k].append(float(v))
            except (TypeError, ValueError):
                tasks[k].append(v)
    tables = {}
    for name in ("ensemble", "widom", "pdf"):
        p = os.path.join(d, "collect", f"{name}.csv")
        tables[name] = _frame(_read_table(p)) if os.path.exists(p) else None
    return SweepResult(d, _frame({k: np.array(v) for k, v in tasks.items()}), **tables)


def _config(config: Config) -> str:
    if not isinstance(config, Config):
        raise TypeError("config must be a softshear.Config")
    return config.toml


def _execute(protocol: str, config: Config, out: Union[str, os.PathLike]) -> Result:
    _softshear.execute(protocol, _config(config), os.fspath(out))
    return load(out)


def run(config: Config, out: Union[str, os.PathLike]) -> Result:
    """A finite-rate shear run into `out` (what `softshear run` does), resuming a checkpoint
    there; returns its Result."""
    return _execute("shear", config, out)


def aqs(config: Config, out: Union[str, os.PathLike]) -> Result:
    """Athermal quasistatic shear into `out` (what `softshear aqs` does)."""
    return _execute("aqs", config, out)


def jamming_point(config: Config, out: Union[str, os.PathLike]) -> Result:
    """The pressure-controlled jamming-point protocol, every sample of `jamming.samples`
    (what `softshear jamming-point` does); its timeseries is the per-sample table."""
    return _execute("jamming_point", config, out)


def flow_curve(config: Config, out: Union[str, os.PathLike]) -> Result:
    """Shear runs over `flow_curve.rates` and the Herschel-Bulkley fits (what `softshear
    flow-curve` does); its timeseries is the flow-curve table."""
    return _execute("flow_curve", config, out)


def sweep(sweep_file: Union[str, os.PathLike], out: Union[str, os.PathLike], jobs: int = 0) -> SweepResult:
    """Plan the sweep file into `out`, run its unfinished tasks on `jobs` cores (0: all) and
    collect the ensemble tables (`softshear sweep plan`, `run`, `collect`). Ctrl-C
    checkpoints the running tasks; calling again resumes."""
    done, total, failed = _softshear.run_sweep(os.fspath(sweep_file), os.fspath(out), jobs)
    if failed:
        raise RuntimeError(f"{failed} of {total} sweep tasks failed; see their error.txt in {out}")
    return load_sweep(out)


class Simulation:
    """A packing to work on step by step, without files: the config's initial configuration
    (a random packing, or system.init_file), FIRE relaxation, shear steps at the config's
    rate and step bounds, and the state and per-particle observables between steps, as numpy
    arrays in particle-id order (copies). `relax()` then `shear(n)` for the run's step count
    gives the bits of `softshear run` for the same config."""

    def __init__(self, config: Config):
        self._sim = _softshear.Simulation(_config(config))
        self.config = config

    def relax(self) -> Dict[str, Any]:
        """FIRE at fixed volume and strain to fire.force_tol, then zero velocities; returns
        the FIRE report (iterations, force_evaluations, fmax, energy, pressure)."""
        return self._sim.relax()

    def shear(self, steps: int) -> None:
        """Advance `steps` shear steps (Ctrl-C stops within 1000 steps, state consistent)."""
        self._sim.shear(int(steps))

    @property
    def step(self) -> int:
        """Shear steps taken since shearing began (a relax starts a new count)."""
        return self._sim.step

    def state(self) -> Dict[str, Any]:
        """positions (N, 3) wrapped into the box, velocities (N, 3) peculiar, radii (N,),
        box_length, offset (Lees-Edwards), strain, step."""
        return self._sim.state()

    def observables(self) -> Dict[str, Any]:
        """sigma_el, sigma_dis, sigma_kin, pressure_el, pressure_dis, pressure_kin, energy,
        z, max_overlap, strain, and per-particle sigma_i (N,) and z_i (N,)."""
        return self._sim.observables()

    def write_xyz(self, path: Union[str, os.PathLike]) -> None:
        """The state as extended XYZ (system.init_file reads it back bit for bit)."""
        self._sim.write_xyz(os.fspath(path))

    def __len__(self) -> int:
        return len(self._sim)
