"""The Python package against the CLI: same validation, same bits, resumable Ctrl-C."""

import importlib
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
needs_cli = pytest.mark.skipif(not os.path.exists(CLI), reason="needs the built CLI (cargo build --release)")


def _optional(module):
    # CI installs every optional reader and sets SOFTSHEAR_CI, so there a missing one fails.
    if os.environ.get("SOFTSHEAR_CI"):
        return importlib.import_module(module)
    return pytest.importorskip(module)


def cli(*args, sets=None):
    extra = []
    for k, v in (sets or {}).items():
        extra += ["--set", f"{k.replace('__', '.')}={softshear._toml_value(v)}"]
    subprocess.run([CLI, *map(str, args), *extra], check=True, capture_output=True)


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


@needs_cli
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
    stopped = softshear.load(out)
    assert not stopped.finished and stopped.checkpointed
    at = stopped.final
    assert at["positions"].shape == (512, 3) and at["step"] > 0
    assert ((at["positions"] >= 0) & (at["positions"] < at["box_length"])).all()
    assert len(stopped.timeseries["strain"]) > 1
    cfg = softshear.Config.from_file(
        MINIMAL, system__n=512, shear__strain=3.0, shear__window=[1.0, 3.0],
        shear__max_strain_step=1e-4)
    r = softshear.run(cfg, out=out)
    assert r.summary["schedule"]["strain"] == pytest.approx(3.0)
    # The resumed run has the bits of one that was never stopped.
    softshear.run(cfg, out=tmp_path / "straight")
    for f in ["timeseries.csv", "final.xyz"]:
        assert (out / f).read_bytes() == (tmp_path / "straight" / f).read_bytes(), f


@needs_cli
def test_simulation_steps_have_the_bits_of_the_cli_run(tmp_path):
    sets = {"output__trajectory_every": 0.2}
    cli("run", MINIMAL, "--out", tmp_path / "cli", sets=sets)
    r = softshear.load(tmp_path / "cli")
    sim = softshear.Simulation(softshear.Config.from_file(MINIMAL, **sets))
    report = sim.relax()
    assert report["iterations"] == r.summary["preparation"]["fire"]["iterations"]
    assert report["fmax"] < r.config.to_dict()["fire"]["force_tol"]
    sim.shear(r.summary["schedule"]["steps"] - 50)
    sim.shear(50)  # in pieces: the same bits as one go
    assert sim.step == r.summary["schedule"]["steps"]
    now, final = sim.state(), r.final
    for k in ("positions", "velocities", "radii"):
        np.testing.assert_array_equal(now[k], final[k], err_msg=k)
    assert now["strain"] == final["strain"] and now["offset"] == final["offset"]
    # Per-particle observables against the CLI's last trajectory frame, and their means
    # against the totals (sigma_el = mean sigma_i, paper Eq. 1; z = mean z_i).
    obs, frame = sim.observables(), r.frames()[-1]
    np.testing.assert_array_equal(obs["sigma_i"], frame["sigma_i"])
    np.testing.assert_array_equal(obs["z_i"], frame["z_i"])
    assert obs["sigma_i"].mean() == pytest.approx(obs["sigma_el"], rel=1e-12)
    assert obs["z_i"].mean() == pytest.approx(obs["z"], rel=1e-15)
    assert obs["sigma_el"] == np.asarray(r.timeseries["sigma_el"])[-1]
    # Reading does not disturb the dynamics: observing between steps keeps the bits.
    a, b = softshear.Simulation(sim.config), softshear.Simulation(sim.config)
    a.relax(), b.relax()
    for _ in range(4):
        a.observables()
        a.shear(25)
    b.shear(100)
    np.testing.assert_array_equal(a.state()["velocities"], b.state()["velocities"])


def test_simulation_round_trips_through_xyz(tmp_path):
    sim = softshear.Simulation(softshear.Config.from_file(MINIMAL))
    sim.relax()
    sim.shear(30)
    sim.write_xyz(tmp_path / "s.xyz")
    again = softshear.Simulation(softshear.Config.from_file(
        MINIMAL, system__init_file=str(tmp_path / "s.xyz")))
    for k in ("positions", "velocities", "radii", "strain"):
        np.testing.assert_array_equal(again.state()[k], sim.state()[k], err_msg=k)
    assert len(again) == 100


JAMMING = {
    "system__n": 128, "system__phi": 0.7, "fire__force_tol": 1e-5, "jamming__pressure": 1e-2,
    "jamming__pressure_tol": 1e-2, "jamming__strain_step": 1e-3, "jamming__strain": 0.002,
    "jamming__average_from": 0.0, "jamming__samples": 2,
}


@needs_cli
def test_jamming_point_and_flow_curve_have_the_bits_of_the_cli(tmp_path):
    cli("jamming-point", MINIMAL, "--out", tmp_path / "cli_jam", sets=JAMMING)
    j = softshear.jamming_point(softshear.Config.from_file(MINIMAL, **JAMMING), tmp_path / "py_jam")
    table = "phi_gamma.csv"
    assert (tmp_path / "cli_jam" / table).read_bytes() == (tmp_path / "py_jam" / table).read_bytes()
    assert j.summary["phi_j"] == softshear.load(tmp_path / "cli_jam").summary["phi_j"]
    assert len(j.timeseries["sample"]) > 2
    flow = {"system__phi": 0.66, "flow_curve__rates": [1e-2, 3e-3], "flow_curve__aqs": False}
    cli("flow-curve", MINIMAL, "--out", tmp_path / "cli_flow", sets=flow)
    f = softshear.flow_curve(softshear.Config.from_file(MINIMAL, **flow), tmp_path / "py_flow")
    table = "flow_curve.csv"
    assert (tmp_path / "cli_flow" / table).read_bytes() == (tmp_path / "py_flow" / table).read_bytes()
    assert list(f.timeseries["rate"]) == [3e-3, 1e-2]


@needs_cli
def test_a_sweep_collects_the_tables_of_the_cli(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f"base = {MINIMAL!r}\n[grid]\n\"shear.rate\" = [1e-2, 3e-3]\n"
        "\"system.seed\" = { from = 1, count = 2 }\n")
    cli("sweep", "plan", sweep, "--out", tmp_path / "cli")
    cli("sweep", "run", tmp_path / "cli", "--jobs", 2)
    cli("sweep", "collect", tmp_path / "cli")
    s = softshear.sweep(sweep, tmp_path / "py", jobs=2)
    for t in ("ensemble.csv", "widom.csv", "pdf.csv"):
        assert (tmp_path / "cli" / "collect" / t).read_bytes() == \
            (tmp_path / "py" / "collect" / t).read_bytes(), t
    assert len(s.tasks["name"]) == 4 and all(s.tasks["done"])
    assert sorted(set(s.tasks["shear.rate"])) == [3e-3, 1e-2]
    assert len(s.ensemble["chi_sigma"]) == 2
    one = s.task(s.tasks["name"][0])
    assert one.finished and one.final["positions"].shape == (100, 3)


@needs_cli
def test_gsd_frames_open_in_gsd_and_freud_computes_an_rdf(tmp_path):
    gsd_hoomd = _optional("gsd.hoomd")
    freud = _optional("freud")
    sets = {"system__n": 500, "output__trajectory_every": 0.1, "output__trajectory_format": "gsd"}
    r = softshear.run(softshear.Config.from_file(MINIMAL, **sets), out=tmp_path / "g")
    frames = r.frames()
    assert len(frames) == 3 and isinstance(frames[-1], gsd_hoomd.Frame)
    f, final = frames[-1], r.final
    L = final["box_length"]
    Lx, Ly, Lz, xy, xz, yz = f.configuration.box
    assert (xz, yz) == (0, 0) and abs(Lx - L) < 1e-5 and abs(xy * L - final["offset"]) < 1e-5
    sigma_end = np.asarray(r.timeseries["sigma_el"])[-1]
    assert np.mean(f.log["particles/sigma_i"]) == pytest.approx(sigma_end, rel=1e-5)
    # Soft spheres at phi = 0.6.
    _check_rdf(freud, f, L)


def _check_rdf(freud, frame, L):
    """freud's g(r) of a GSD frame of soft particles: no pairs well inside contact, the first
    peak at contact (d = 1 to 1.4), and g -> 1 at large r."""
    box = freud.box.Box.from_box(frame.configuration.box)
    xy = frame.configuration.box[3]
    r_max = 0.45 * L / np.sqrt(1 + xy * xy)
    rdf = freud.density.RDF(bins=60, r_max=r_max).compute(system=(box, frame.particles.position))
    g, centers = np.asarray(rdf.rdf), np.asarray(rdf.bin_centers)
    assert g[centers < 0.8].max() == 0
    assert 0.9 < centers[np.argmax(g)] < 1.5
    assert 0.8 < g[centers > 0.75 * r_max].mean() < 1.2
    return box


AQS = {"aqs__strain_step": 1e-3, "aqs__strain": 0.01, "aqs__window": [0.0, 0.01]}


@needs_cli
def test_aqs_has_the_bits_of_the_cli(tmp_path):
    cli("aqs", MINIMAL, "--out", tmp_path / "cli", sets=AQS)
    a = softshear.aqs(softshear.Config.from_file(MINIMAL, **AQS), tmp_path / "py")
    for f in ("aqs.csv", "drops.csv"):
        assert (tmp_path / "cli" / f).read_bytes() == (tmp_path / "py" / f).read_bytes(), f
    # The table the helper hands back is aqs.csv: one row per step (and the relaxed start).
    strain = np.asarray(a.timeseries["strain"])
    assert len(strain) == 11 and np.allclose(np.diff(strain), 1e-3)
    assert np.all(np.asarray(a.timeseries["fmax"]) < 1e-8)
    assert a.summary["sigma_y"] == softshear.load(tmp_path / "cli").summary["sigma_y"]


@needs_cli
def test_velocity_correlation_reads_the_clis_table(tmp_path):
    sets = {"output__correlation_every": 0.02}
    cli("run", MINIMAL, "--out", tmp_path / "cli", sets=sets)
    r = softshear.run(softshear.Config.from_file(MINIMAL, **sets), tmp_path / "py")
    assert (tmp_path / "cli" / "velocity_correlation.csv").read_bytes() == \
        (tmp_path / "py" / "velocity_correlation.csv").read_bytes()
    c = r.velocity_correlation
    rows = (tmp_path / "cli" / "velocity_correlation.csv").read_text().splitlines()
    assert len(c["r"]) == len(rows) - 1
    # Column by column the numbers of the file (NaN where a bin has no pairs).
    last = rows[-1].split(",")
    assert float(last[0]) == c["r"][len(c["r"]) - 1]
    full = np.asarray(c["c_full"])
    filled = np.asarray(c["pairs_full"]) > 0
    assert filled.any() and np.all(np.isnan(full[~filled])) and np.all(np.abs(full[filled]) <= 1.0 + 1e-12)
    assert r.summary["velocity_correlation"]["samples"] > 0
    # A run that did not sample has none.
    assert softshear.run(softshear.Config.from_file(MINIMAL), tmp_path / "none").velocity_correlation is None


@needs_cli
def test_a_constant_pressure_run_has_the_bits_of_the_cli(tmp_path):
    sets = {"shear__pressure": 1e-2, "system__phi": 0.64}
    cli("run", MINIMAL, "--out", tmp_path / "cli", sets=sets)
    r = softshear.run(softshear.Config.from_file(MINIMAL, **sets), tmp_path / "py")
    assert (tmp_path / "cli" / "timeseries.csv").read_bytes() == \
        (tmp_path / "py" / "timeseries.csv").read_bytes()
    phi = np.asarray(r.timeseries["phi"])
    assert phi[0] == pytest.approx(0.64) and np.ptp(phi) > 1e-4
    cp = r.summary["constant_pressure"]
    assert cp["target_pressure"] == 1e-2 and cp["mu"]["mean"] > 0


@needs_cli
def test_a_2d_run_gives_plane_arrays_and_freud_a_2d_rdf(tmp_path):
    _optional("gsd.hoomd")
    freud = _optional("freud")
    sets = {"system__dimension": 2, "system__phi": 0.85, "system__n": 500,
            "output__trajectory_every": 0.1, "output__trajectory_format": "gsd"}
    r = softshear.run(softshear.Config.from_file(MINIMAL, **sets), out=tmp_path / "g2")
    final = r.final
    assert final["dimension"] == 2
    assert final["positions"].shape == (500, 2) and final["velocities"].shape == (500, 2)
    f = r.frames()[-1]
    assert f.configuration.dimensions == 2
    # Soft disks at phi = 0.85, just above the 2D jamming point, in freud's 2D box.
    assert _check_rdf(freud, f, final["box_length"]).is2D
