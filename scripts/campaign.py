#!/usr/bin/env python3
"""Carry a long `softshear reproduce` campaign across machines through git.

A campaign runs in a work directory outside the repository (its full series are 6 MB a task
and its checkpoints change every few minutes). This script keeps `results/<name>/` in the
repository as the committed form of that directory, and rebuilds the work directory from it:

    scripts/campaign.py sync    WORK RESULTS [--checkpoints]  # finished tasks; with the flag
                                                              # (after SIGINT) stopped ones too
    scripts/campaign.py restore RESULTS WORK   # on a fresh machine, then rerun the same command
    scripts/campaign.py adopt   FROM TO        # the finished tasks of sweep FROM that sweep TO
                                               # plans too (the same physics hash, another name)
    scripts/campaign.py union   OUT PLAN SWEEP... [--task-dirs DIR...] [--stage NAME=DIR...]
        # a reproduction directory OUT over several committed sweeps, for `softshear plot OUT`:
        # OUT/plan.json from PLAN, OUT/sweep/tasks.json the union of the SWEEPs' task tables
        # (the first table that plans a name wins), OUT/sweep/tasks/<name> a relative symlink
        # to the first of the SWEEPs and task dirs holding that task finished, and each stage
        # (aqs, jamming) a relative symlink (NAME=DIR1,DIR2: a directory of links sample=K,
        # the AQS samples `softshear plot` averages)
    scripts/campaign.py summary REPORT [--against OTHER] [--rates R,R...]
        # the README's tables of a drawn report (REPORT/headline.json): the finished and
        # planned tasks of REPORT/sweep, each rate's chi_sigma and chi_z peak (position, the
        # union of the estimators' 90 % intervals, height, its union, P(interior)), the
        # finished seeds per (rate, phi), the AQS yield stress, and the verdicts that differ
        # from OTHER's
    scripts/campaign.py splice FILE NAME < TEXT
        # TEXT in place of what FILE holds between the lines <!-- NAME:begin --> and
        # <!-- NAME:end --> (the README's campaign tables, kept by `resolution.sh report`);
        # exit 1, FILE untouched, when it lacks the pair

    scripts/campaign.py status  SWEEP...   # per sweep: finished, checkpointed and pending
        # tasks, and each task a live process holds (its run.lock) with the strain its series
        # has reached

    scripts/campaign.py same    RUN TASK   # a rerun of committed task TASK (its config.toml,
        # into RUN) against TASK: every physical field of summary.json and every row of the
        # series' committed columns equal (the check of a rebuilt campaign binary); exit 1 if not

    --skip-in OTHER (with sync, repeatable): leave out the sweep tasks that OTHER (another
    committed campaign whose finished tasks this sweep shares, as results/resolution shares
    results/lowrate's) already holds finished, so that no task is committed twice.
    --no-series (with sync): a finished task without its series (config.toml and summary.json
    only), for a sweep no stress-strain figure draws (the N series: `sweep collect` keeps such
    a task in the ensemble and the peaks and leaves it out of P(sigma)); checkpointed tasks
    keep theirs, which a resume needs.

What `sync` commits per task directory of the sweep:
- finished (summary.json present): config.toml, summary.json and timeseries.csv.gz, the
  strain, sigma_el and z columns of timeseries.csv (what the stress-strain figures and P(sigma)
  read; the other columns' window means are in summary.json), 0.4 MB instead of 6 MB;
- in progress (checkpoint.json present, the run stopped): config.toml, checkpoint.json.gz and
  timeseries.partial.csv.gz, the whole series so far, which `restore` puts back byte for byte
  so that the resumed run gives the same bits as an uninterrupted one.
Stage directories other than the sweep (aqs/, collect/, figures/) and the top-level files are
copied as they are, except locks, and checkpoints unless the flag is given (then gzipped, like
a task's, and dropped once the stage has its summary.json); an AQS sample's aqs.csv becomes
aqs.csv.gz once it has finished, aqs.partial.csv.gz (with the flag) while it has not. gzip
output is deterministic (mtime 0).
"""
import gzip
import json
import os
import shutil
import sys
import tomllib
from pathlib import Path

KEEP_COLUMNS = ("strain", "sigma_el", "z")
SKIP = {"run.lock", "checkpoint.json", "timeseries.csv"}
# A stopped run's series, committed gzipped beside its checkpoint under another name (sync) and
# put back under its own (restore).
PARTIAL = {"timeseries.csv": "timeseries.partial.csv.gz", "aqs.csv": "aqs.partial.csv.gz"}
UNPARTIAL = {v: k for k, v in PARTIAL.items()}


def write_gz(path: Path, data: bytes) -> None:
    # A stage's first sync: its directory is not in results/ yet (AQS seed 4, session 42).
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as raw:
        with gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=9, mtime=0, filename="") as f:
            f.write(data)
    tmp.replace(path)


def reduced_series(text: str) -> bytes:
    lines = text.splitlines()
    head = lines[0].split(",")
    idx = [head.index(c) for c in KEEP_COLUMNS]
    out = [",".join(KEEP_COLUMNS)]
    for line in lines[1:]:
        v = line.split(",")
        if len(v) == len(head):
            out.append(",".join(v[i] for i in idx))
    return ("\n".join(out) + "\n").encode()


def sync_task(src: Path, dst: Path, checkpoints: bool, series_too: bool = True) -> str:
    if (src / "summary.json").exists():
        dst.mkdir(parents=True, exist_ok=True)
        for name in ("config.toml", "summary.json"):
            shutil.copyfile(src / name, dst / name)
        series = src / "timeseries.csv"
        if series.exists() and series_too:
            write_gz(dst / "timeseries.csv.gz", reduced_series(series.read_text()))
        for stale in ("checkpoint.json.gz", "timeseries.partial.csv.gz"):
            (dst / stale).unlink(missing_ok=True)
        return "done"
    if (src / "checkpoint.json").exists():
        if not checkpoints:
            return "running"
        dst.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src / "config.toml", dst / "config.toml")
        write_gz(dst / "checkpoint.json.gz", (src / "checkpoint.json").read_bytes())
        write_gz(dst / "timeseries.partial.csv.gz", (src / "timeseries.csv").read_bytes())
        return "checkpointed"
    return "pending"


def sync(work: Path, results: Path, checkpoints: bool, skip_in: list, series_too: bool = True) -> None:
    counts = {"done": 0, "checkpointed": 0, "running": 0, "pending": 0}
    for p in sorted(work.rglob("*")):
        rel = p.relative_to(work)
        if rel.parts[:2] == ("sweep", "tasks") or p.is_dir():
            continue
        if p.name == "checkpoint.json" and checkpoints:
            # A stage stopped mid-run (the AQS stage is an hour and a half on one core).
            write_gz(results / rel.with_name("checkpoint.json.gz"), p.read_bytes())
            continue
        if p.name in SKIP:
            continue
        if rel.parts[0] == "jamming" or p.name.endswith(".tmp"):
            continue  # the jamming stage is a link to a committed run
        if p.name == "aqs.csv":
            # An AQS sample's series, gzipped: whole when it has finished, and as the partial
            # series that `restore` puts back beside its checkpoint when it has not.
            if (p.parent / "summary.json").exists():
                write_gz(results / rel.with_name("aqs.csv.gz"), p.read_bytes())
            elif checkpoints:
                write_gz(results / rel.with_name(PARTIAL[p.name]), p.read_bytes())
            continue
        (results / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(p, results / rel)
    for done in results.glob("*/summary.json"):
        (done.parent / "checkpoint.json.gz").unlink(missing_ok=True)
        (done.parent / "aqs.partial.csv.gz").unlink(missing_ok=True)
    link = work / "jamming"
    if link.is_symlink() and not (results / "jamming").exists():
        (results / "jamming").symlink_to("../jamming_n1000")
    tasks = work / "sweep" / "tasks"
    for t in sorted(tasks.iterdir()) if tasks.exists() else []:
        if any((o / "sweep" / "tasks" / t.name / "summary.json").exists() for o in skip_in):
            continue
        counts[sync_task(t, results / "sweep" / "tasks" / t.name, checkpoints, series_too)] += 1
    print(", ".join(f"{v} {k}" for k, v in counts.items()))


def restore(results: Path, work: Path) -> None:
    for p in sorted(results.rglob("*")):
        rel = p.relative_to(results)
        if p.is_dir() or rel.parts[0] == "jamming":
            continue
        dst = work / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if p.name == "checkpoint.json.gz":
            dst.with_name("checkpoint.json").write_bytes(gzip.decompress(p.read_bytes()))
        elif p.name in UNPARTIAL:
            dst.with_name(UNPARTIAL[p.name]).write_bytes(gzip.decompress(p.read_bytes()))
        else:
            # copy, not copyfile: a script (the chain) keeps its executable bit
            shutil.copy(p, dst)
    jam = work / "jamming"
    if not jam.exists():
        jam.symlink_to((results / "jamming").resolve())
    print(f"restored {results} into {work}")


def adopt(src: Path, dst: Path) -> None:
    """Link into sweep `dst` every finished task of sweep `src` that `dst` plans under another
    name with the same physics hash (results/resolution_n's N = 1000 tasks are
    results/resolution's, named with their N): the same config, so the same bits, run once."""
    finished = {}
    for t in json.loads((src / "tasks.json").read_text())["tasks"]:
        d = src / "tasks" / t["name"]
        if (d / "summary.json").exists():
            finished.setdefault(t["hash"], d)
    count = 0
    for t in json.loads((dst / "tasks.json").read_text())["tasks"]:
        d, have = dst / "tasks" / t["name"], finished.get(t["hash"])
        if have is None or d.exists():
            continue
        d.mkdir(parents=True)
        for f in have.iterdir():
            if f.is_file() and f.name != "run.lock":
                try:
                    os.link(f, d / f.name)
                except OSError:
                    shutil.copyfile(f, d / f.name)
        count += 1
    print(f"adopted {count} finished tasks of {src} into {dst}")


def union(out: Path, plan: Path, sweeps: list, task_dirs: list, stages: dict) -> None:
    tasks, names, version = [], set(), None
    for sw in sweeps:
        table = json.loads((sw / "tasks.json").read_text())
        version = version or table["softshear_version"]
        for t in table["tasks"]:
            if t["name"] not in names:
                names.add(t["name"])
                tasks.append(dict(t, id=len(tasks)))
    sdir = out / "sweep"
    if (sdir / "tasks").exists():
        shutil.rmtree(sdir / "tasks")
    (sdir / "tasks").mkdir(parents=True)
    shutil.copyfile(plan, out / "plan.json")
    table = {"softshear_version": version, "tasks": tasks}
    (sdir / "tasks.json").write_text(json.dumps(table, indent=2) + "\n")
    homes = [sw / "tasks" for sw in sweeps] + task_dirs
    linked = 0
    for t in tasks:
        for h in homes:
            d = h / t["name"]
            if (d / "summary.json").exists():
                link = sdir / "tasks" / t["name"]
                link.symlink_to(os.path.relpath(d.resolve(), link.parent.resolve()))
                linked += 1
                break
    for name, ds in stages.items():
        link = out / name
        if link.is_symlink() or link.is_file():
            link.unlink()
        elif link.exists():
            shutil.rmtree(link)
        if len(ds) == 1:
            link.symlink_to(os.path.relpath(ds[0].resolve(), out.resolve()))
            continue
        # Several samples of a stage (AQS seeds): a directory of links, one per sample.
        link.mkdir()
        for k, d in enumerate(ds, 1):
            (link / f"sample={k}").symlink_to(os.path.relpath(d.resolve(), link.resolve()))
    print(f"{len(tasks)} tasks planned in {sdir}, {linked} finished ones linked")


# Fields of summary.json that time or name the run, not its physics.
NOT_PHYSICS = {"performance", "wall_s", "softshear_version", "version", "threads", "host"}


def same(run: Path, task: Path) -> list:
    """The differences between a rerun and the committed task it reran (empty: the same bits)."""
    diffs = []

    def walk(a, b, at):
        if isinstance(b, dict) and isinstance(a, dict):
            for k in b:
                if k in NOT_PHYSICS:
                    continue
                if k not in a:
                    diffs.append(f"{at}{k}: missing in the rerun")
                else:
                    walk(a[k], b[k], f"{at}{k}.")
        elif a != b:
            diffs.append(f"{at[:-1]}: {a!r} (rerun) != {b!r} (committed)")

    walk(json.loads((run / "summary.json").read_text()),
         json.loads((task / "summary.json").read_text()), "")
    mine = (run / "timeseries.csv").read_text().splitlines()
    theirs = gzip.decompress((task / "timeseries.csv.gz").read_bytes()).decode().splitlines()
    head_m, head_t = mine[0].split(","), theirs[0].split(",")
    cols = [(head_m.index(c), head_t.index(c)) for c in head_t if c in head_m]
    if len(cols) < len(head_t):
        diffs.append(f"series: the rerun lacks columns of {head_t}")
    if len(mine) != len(theirs):
        diffs.append(f"series: {len(mine) - 1} rows (rerun) != {len(theirs) - 1} (committed)")
    for k, (a, b) in enumerate(zip(mine[1:], theirs[1:])):
        a, b = a.split(","), b.split(",")
        if any(a[i] != b[j] for i, j in cols):
            diffs.append(f"series row {k + 1} differs")
            break
    return diffs


def fmt_rate(r: float) -> str:
    return f"{r:.0e}".replace("e-0", "e-")


def summary(report: Path, against, rates) -> str:
    """Markdown: the peaks of `report`'s headline.json at `rates` (all when empty), the
    finished seeds per (rate, phi) of its sweep, its AQS yield stress, and the scorecard
    verdicts that differ from `against`'s."""
    def wanted(rate: float) -> bool:
        return not rates or any(abs(rate / r - 1) < 1e-9 for r in rates)

    h = json.loads((report / "headline.json").read_text())
    out = []
    table = report / "sweep" / "tasks.json"
    tasks = json.loads(table.read_text())["tasks"] if table.exists() else []
    done = [t for t in tasks if (report / "sweep" / "tasks" / t["name"] / "summary.json").exists()]
    if tasks:
        out += [f"{len(done)} of the {len(tasks)} planned tasks finished.", ""]
    out += ["| rate | observable | peak φ | union of the 90 % intervals | height | union | "
           "P(interior) |", "|---|---|---|---|---|---|---|"]
    peaks = sorted(h["peaks"], key=lambda p: (p["rate"], p["observable"]))
    for p in peaks:
        if not wanted(p["rate"]):
            continue
        q = p["point"]
        name = {"chi_sigma": "χ_σ", "chi_z": "χ_z"}.get(p["observable"], p["observable"])
        lo, hi = q["phi_union"]
        clo, chi = q["chi_union"]
        out.append(f"| {fmt_rate(p['rate'])} | {name} | {q['phi_peak']:.4f} | "
                   f"[{lo:.4f}, {hi:.4f}] | {q['chi_peak']:.1f} | [{clo:.1f}, {chi:.1f}] | "
                   f"{q['p_interior']:.2f} |")
    if tasks:
        # The finished seeds per (rate, phi) of the drawn sweep.
        seeds = {}
        for t in done:
            key = dict(kv.split("=", 1) for kv in t["name"].split("_"))
            rate, phi = float(key["rate"]), float(key["phi"])
            if not wanted(rate):
                continue
            seeds.setdefault(rate, {}).setdefault(phi, []).append(int(key["seed"]))
        out += ["", "| rate | φ (finished seeds) |", "|---|---|"]
        for rate in sorted(seeds):
            cells = ", ".join(f"{phi:g} ({len(v)})" for phi, v in sorted(seeds[rate].items()))
            out.append(f"| {fmt_rate(rate)} | {cells} |")
    y = h.get("sigma_y")
    if y:
        out += ["", f"AQS yield stress σ_Y = {y['mean']:.3e} ± {y['se']:.2e}."]
    sizes = [r for r in h.get("finite_size", []) if wanted(r["rate"])]
    if sizes:
        # Our own finding (#33 item 6): the peak against N, per observable and rate.
        out += ["", "| rate | observable | N (fewest samples): peak φ; height | height | "
                "d ln χ / d ln N | position |", "|---|---|---|---|---|---|"]
        for r in sorted(sizes, key=lambda r: (r["rate"], r["observable"])):
            name = {"chi_sigma": "χ_σ", "chi_z": "χ_z"}.get(r["observable"], r["observable"])
            cells = [(p["n"], f"{p['n']:g} ({p.get('samples') or '?'}): {p['phi_peak']:.4f}, "
                      f"{p['chi_peak']:.1f}") for p in r["peaks"]]
            cells += [(n, f"{n:g}: left out ({why})") for n, why in r.get("left_out", [])]
            cells = "; ".join(c for _, c in sorted(cells))
            words = r["text"]  # the report's own words (finite_size::SizeText)
            out.append(f"| {fmt_rate(r['rate'])} | {name} | {cells} | {words['height']} | "
                       f"{words['exponent']} | {words['position']} |")
    if against:
        old = {s["key"]: s for s in json.loads((against / "headline.json").read_text())["scorecard"]}
        score = h["scorecard"]
        n = sum(s["verdict"] == "reproduced" for s in score)
        out += ["", f"{n} of {len(score)} claims reproduced. Verdicts that differ from "
                f"`{against}`:", ""]
        for s in score:
            o = old.get(s["key"])
            was = o["verdict"] if o else "not run"
            if was != s["verdict"]:
                out.append(f"- {s['claim']}: {was.replace('_', ' ')} → "
                           f"**{s['verdict'].replace('_', ' ')}**")
    return "\n".join(out)


def splice(path: Path, name: str, text: str) -> bool:
    """`text` in place of the lines between `path`'s markers for `name`; False (and `path`
    untouched) when the pair is not there once, in order."""
    begin, end = f"<!-- {name}:begin -->\n", f"<!-- {name}:end -->\n"
    s = path.read_text()
    if s.count(begin) != 1 or s.count(end) != 1 or s.index(begin) > s.index(end):
        return False
    head, rest = s.split(begin)
    tail = rest.split(end)[1]
    path.write_text(head + begin + text.rstrip("\n") + "\n" + end + tail)
    return True


def status(sweep: Path) -> str:
    """One sweep's progress: counts, then the tasks held by a live process, with their strain."""
    tasks = json.loads((sweep / "tasks.json").read_text())["tasks"]
    counts = {"finished": 0, "checkpointed": 0, "pending": 0}
    held = []
    for t in tasks:
        d = sweep / "tasks" / t["name"]
        if (d / "summary.json").exists():
            counts["finished"] += 1
            continue
        counts["checkpointed" if (d / "checkpoint.json").exists() else "pending"] += 1
        lock = d / "run.lock"
        pid = lock.read_text().split()[-1] if lock.exists() else ""
        if pid and Path("/proc", pid).exists():
            cfg = tomllib.loads((d / "config.toml").read_text())
            series = d / "timeseries.csv"
            last = series.read_text().rstrip("\n").rsplit("\n", 1)[-1] if series.exists() else ""
            strain = last.split(",")[0] if last and last[0].isdigit() else "0"
            held.append(f"  id {t['id']} {t['name']}: pid {pid}, strain {float(strain):.3f} of "
                        f"{cfg['shear']['strain']}")
    head = f"{sweep}: {len(tasks)} tasks, " + ", ".join(f"{v} {k}" for k, v in counts.items())
    left = core_hours_left(sweep, tasks)
    if left:
        head += f"; about {left:.1f} core-hours of shearing left"
    return "\n".join([head] + held)


def core_hours_left(sweep: Path, tasks: list) -> float:
    """The shear time the unfinished tasks of a sweep still need, each counted as the median
    `shear_wall_s` of the finished tasks of its curve (its name without phi and the seed; the
    whole sweep's median where a curve has none finished), a checkpointed one in full: an
    estimate for planning, which leaves the preparations out."""
    def curve(name: str) -> str:
        return "_".join(p for p in name.split("_") if p.split("=")[0] not in ("phi", "seed"))

    walls, todo = {}, []
    for t in tasks:
        f = sweep / "tasks" / t["name"] / "summary.json"
        if f.exists():
            wall = json.loads(f.read_text()).get("performance", {}).get("shear_wall_s")
            if wall:
                walls.setdefault(curve(t["name"]), []).append(wall)
        else:
            todo.append(curve(t["name"]))
    every = sorted(w for v in walls.values() for w in v)
    if not todo or not every:
        return 0.0
    median = lambda v: sorted(v)[len(v) // 2]
    return sum(median(walls[c]) if c in walls else median(every) for c in todo) / 3600


if __name__ == "__main__":
    argv = sys.argv[1:]
    skip_in = []
    while "--skip-in" in argv:
        k = argv.index("--skip-in")
        skip_in.append(Path(argv[k + 1]))
        del argv[k : k + 2]
    if argv[:1] == ["union"]:
        opts = {"--task-dirs": [], "--stage": []}
        rest, key = [], None
        for a in argv[1:]:
            if a in opts:
                key = a
            elif key:
                opts[key].append(a)
            else:
                rest.append(a)
        if len(rest) < 3:
            sys.exit(__doc__)
        stages = dict(kv.split("=", 1) for kv in opts["--stage"])
        union(Path(rest[0]), Path(rest[1]), [Path(r) for r in rest[2:]],
              [Path(d) for d in opts["--task-dirs"]],
              {k: [Path(p) for p in v.split(",")] for k, v in stages.items()})
        sys.exit(0)
    if argv[:1] == ["summary"] and len(argv) >= 2:
        opt = lambda k: argv[argv.index(k) + 1] if k in argv else None
        against, rates = opt("--against"), opt("--rates")
        print(summary(Path(argv[1]), against and Path(against),
                      [float(r) for r in rates.split(",")] if rates else []))
        sys.exit(0)
    if argv[:1] == ["splice"] and len(argv) == 3:
        if not splice(Path(argv[1]), argv[2], sys.stdin.read()):
            sys.exit(f"{argv[1]}: no single <!-- {argv[2]}:begin --> ... <!-- {argv[2]}:end --> pair")
        sys.exit(0)
    if argv[:1] == ["status"] and len(argv) >= 2:
        print("\n".join(status(Path(a)) for a in argv[1:]))
        sys.exit(0)
    if argv[:1] == ["same"] and len(argv) == 3:
        diffs = same(Path(argv[1]), Path(argv[2]))
        print("\n".join(diffs) if diffs else f"{argv[1]}: the same bits as {argv[2]}")
        sys.exit(1 if diffs else 0)
    args = [a for a in argv if a not in ("--checkpoints", "--no-series")]
    if len(args) != 3 or args[0] not in ("sync", "restore", "adopt"):
        sys.exit(__doc__)
    a, b = Path(args[1]), Path(args[2])
    if args[0] == "sync":
        sync(a, b, "--checkpoints" in argv, skip_in, "--no-series" not in argv)
    elif args[0] == "adopt":
        adopt(a, b)
    else:
        restore(a, b)
