"""The Python package against the CLI: same validation, same bits, resumable Ctrl-C."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import softshear

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MINIMAL = os.path.join(ROOT, "tests", "good", "minimal.toml")
CLI = os.environ.get("SOFTSHEAR_CLI", os.path.join(ROOT, "target", "release", "softshear"))


def test_a_bad_value_raises_the_clis_message():
    with pytest.raises(ValueError, match=r"shear.rate = -1: must be > 0"):
        softshear.Config.from_file(MINIMAL, shear__rate=-1)
    with pytest.raises(ValueError, match="unknown field"):
        softshear.Config.from_dict({"shear": {"speed": 1.0}})


def test_config_forms_agree():
    a = softshear.Config.from_file(MINIMAL, shear__rate=3e-3)
    b = softshear.Config.from_dict({**{"system.n": 100, "system.phi": 0.6}, "shear": {
        "rate": 3e-3, "strain": 0.2, "window": [0.1, 0.2], "max_strain_step": 1e-3}})
    assert a.toml == b.toml
    assert a.to_dict()["shear"]["rate"] == 3e-3


@pytest.mark.skipif(not os.path.exists(CLI), reason="needs the built CLI (cargo build --release)")
def test_a_run_has_the_bits_of_the_cli(tmp_path):
    subprocess.run([CLI, "run", MINIMAL, "--out", str(tmp_path / "cli")], check=True,
                   capture_output=True)
    r = softshear.run(softshear.Config.from_file(MINIMAL), out=tmp_path / "py")
    for f in ["timeseries.csv", "final.xyz"]:
        assert (tmp_path / "cli" / f).read_bytes() == (tmp_path / "py" / f).read_bytes(), f
    ts = r.timeseries
    sigma = np.asarray(ts["sigma_el"])
    window = (np.asarray(ts["strain"]) > 0.1) & np.isfinite(sigma)
    assert r.summary["steady_state"]["samples"] > 0 and sigma[window].mean() > 0
    again = softshear.load(tmp_path / "py")
    assert again.summary == r.summary


def test_ctrl_c_checkpoints_and_the_next_call_resumes(tmp_path):
    out = tmp_path / "run"
    code = (
        "import softshear, sys\n"
        f"c = softshear.Config.from_file({MINIMAL!r}, system__n=512, shear__strain=3.0,"
        " shear__window=[1.0, 3.0], shear__max_strain_step=1e-4)\n"
        f"softshear.run(c, out={str(out)!r})\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, text=True)
    series = out / "timeseries.csv"
    t0 = time.time()
    while not (series.exists() and series.stat().st_size > 2000):
        assert time.time() - t0 < 120 and p.poll() is None, "the run never started"
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode != 0 and "KeyboardInterrupt" in err, err
    assert (out / "checkpoint.json").exists() and not (out / "summary.json").exists()
    r = softshear.run(softshear.Config.from_file(
        MINIMAL, system__n=512, shear__strain=3.0, shear__window=[1.0, 3.0],
        shear__max_strain_step=1e-4), out=out)
    assert r.summary["schedule"]["strain"] == pytest.approx(3.0)
