"""softshear from Python: the same engine and protocols as the CLI (same bits for the same
config), run with the GIL released; Ctrl-C checkpoints the run and raises KeyboardInterrupt,
and calling the same function again resumes it.

    import softshear
    cfg = softshear.Config.from_file("examples/quick.toml", shear__rate=1e-3)
    result = softshear.run(cfg, out="out/quick")
    result.summary["steady_state"]["chi_sigma"]
    result.timeseries["sigma_el"]          # numpy array (a DataFrame with pandas installed)
"""

from __future__ import annotations

import csv
import gzip
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np

from . import _softshear

__all__ = ["Config", "Result", "run", "aqs", "load"]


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
    """A finished run directory."""

    dir: str
    summary: Dict[str, Any]
    timeseries: Any = field(repr=False)

    @property
    def config(self) -> Config:
        return Config.from_dict(self.summary["config"])


def _read_table(path: str) -> Dict[str, np.ndarray]:
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    data = np.array([[float(x) for x in r] for r in rows[1:]], dtype=float).reshape(-1, len(cols))
    return {c: data[:, k] for k, c in enumerate(cols)}


def _frame(table: Dict[str, np.ndarray]) -> Any:
    try:
        import pandas as pd
    except ImportError:
        return table
    return pd.DataFrame(table)


def load(dir: Union[str, os.PathLike]) -> Result:
    """A finished run directory (shear or AQS) as a Result: `summary` (dict) and
    `timeseries` (a pandas DataFrame when pandas is installed, else a dict of numpy arrays:
    timeseries.csv, its .gz form, or aqs.csv)."""
    d = os.fspath(dir)
    with open(os.path.join(d, "summary.json")) as f:
        summary = json.load(f)
    for name in ("timeseries.csv", "timeseries.csv.gz", "aqs.csv"):
        p = os.path.join(d, name)
        if os.path.exists(p):
            return Result(d, summary, _frame(_read_table(p)))
    return Result(d, summary, None)


def _execute(protocol: str, config: Config, out: Union[str, os.PathLike]) -> Result:
    if not isinstance(config, Config):
        raise TypeError("config must be a softshear.Config")
    _softshear.execute(protocol, config.toml, os.fspath(out))
    return load(out)


def run(config: Config, out: Union[str, os.PathLike]) -> Result:
    """A finite-rate shear run into `out` (what `softshear run` does), resuming a checkpoint
    there; returns its Result."""
    return _execute("shear", config, out)


def aqs(config: Config, out: Union[str, os.PathLike]) -> Result:
    """Athermal quasistatic shear into `out` (what `softshear aqs` does)."""
    return _execute("aqs", config, out)
