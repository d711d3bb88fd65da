//! The whole chain on the tiny preset: sweep, AQS, jamming point, Ising, every figure (PNG of
//! the expected size and SVG) and the report, in seconds.

use softshear::reproduce::{self, Done, Preset, Stages};
use std::sync::atomic::AtomicBool;

const FIGURES: [&str; 10] = [
    "fig1a_sigma",
    "fig1b_chi_sigma",
    "fig3_widom",
    "fig4a_z",
    "fig4b_chi_z",
    "figA1_flow_curve",
    "figA2_jamming",
    "figA5a_ising_m",
    "figA5b_ising_chi",
    "xi",
];

/// The tiny preset reproduced into `out` to the end (reusing what `out` holds).
fn reproduce_tiny(out: &std::path::Path) -> Box<reproduce::Headline> {
    reproduce_preset(Preset::Tiny, out, None)
}

fn reproduce_preset(
    preset: Preset,
    out: &std::path::Path,
    beside: Option<&std::path::Path>,
) -> Box<reproduce::Headline> {
    let stop = AtomicBool::new(false);
    let st = Stages { jobs: 2, stop: &stop, progress: &|_m: &str| {}, beside };
    match reproduce::reproduce(&reproduce::plan(preset), out, &st).unwrap() {
        Done::Finished(h) => h,
        Done::Interrupted => panic!("interrupted"),
    }
}

#[test]
fn tiny_reproduction_draws_every_figure_and_reports() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    let h = reproduce_tiny(out);
    let figs = out.join("figures");
    let mut names: Vec<String> = FIGURES.iter().map(|s| s.to_string()).collect();
    for rate in ["1e-3", "1e-2"] {
        for f in ["fig2_stress_strain_rate_", "figA3_stress_strain_linear_rate_", "figA4_pdf_rate_"]
        {
            names.push(format!("{f}{rate}"));
        }
    }
    for n in &names {
        let png = std::fs::read(figs.join(format!("{n}.png")))
            .unwrap_or_else(|_| panic!("{n}.png missing"));
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let hgt = u32::from_be_bytes(png[20..24].try_into().unwrap());
        assert_eq!((w, hgt), (softshear::plot::WIDTH, softshear::plot::HEIGHT), "{n}");
        assert!(figs.join(format!("{n}.svg")).exists(), "{n}.svg missing");
    }
    // The tables behind the figures: 3 phi x 2 rates, a Widom point per rate and observable.
    let ens = std::fs::read_to_string(out.join("sweep/collect/ensemble.csv")).unwrap();
    let header: Vec<&str> = ens.lines().next().unwrap().split(',').collect();
    for c in [
        "phi",
        "rate",
        "samples",
        "sigma_el",
        "sigma_el_se",
        "chi_sigma",
        "chi_z",
        "chi_sigma_pooled",
        "xi",
        "xi_se",
    ] {
        assert!(header.contains(&c), "ensemble.csv lacks {c}");
    }
    assert_eq!(ens.lines().count(), 1 + 6);
    assert_eq!(h.peaks.len(), 4);
    assert!(h.phi_j.is_some() && h.sigma_y.is_some());
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("Headline numbers") && report.contains("figures/fig3_widom.png"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_eq!(html.matches("data:image/png;base64,").count(), names.len());
    // A real page: Markdown rendered to HTML (no raw '#' headings or pipe tables left), the
    // scorecard and the other tables as <table>, each figure inline in its own section.
    assert!(!html.contains("<pre>") && !html.contains("\n## ") && !html.contains("|---|"));
    for heading in ["Claims scorecard", "Headline numbers", "Fig. 1: stress", "Fig. 3: Widom lines"]
    {
        assert!(html.contains(&format!("<h2>{heading}")), "no <h2> {heading}");
    }
    assert!(html.matches("<table>").count() >= 5, "tables: {}", html.matches("<table>").count());
    assert_eq!(html.matches("<table>").count(), html.matches("</table>").count());
    let fig1 = html.find("<h2>Fig. 1:").unwrap();
    let fig3 = html.find("<h2>Fig. 3:").unwrap();
    let img = html.find("<img src=\"data:image/png;base64,").unwrap();
    assert!(fig1 < img && img < fig3, "the first figure sits in its section");
    // The scorecard has a verdict for every claim.
    assert!(h.scorecard.len() >= 14);
    // "No peak in [0.62, 0.65] at 1e-2" is judged on the grid inside that range: the tiny
    // grid has 0.62 and 0.64 there (0.66 is outside), too few for a peak.
    let fast = h.scorecard.iter().find(|c| c.key == "no_peak_fast").unwrap();
    assert_eq!(fast.verdict, softshear::reproduce::scorecard::Verdict::NotRun);
    assert!(fast.measured.starts_with("fewer than three grid points"), "{}", fast.measured);
    for c in &h.scorecard {
        assert!(
            html.contains(&c.claim.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")),
            "{}",
            c.claim
        );
    }
    // The numbers, not only the structure: phi_J recomputed from the jamming stage's samples
    // is the headline's and is printed in the report; each Widom peak's phi is in it too.
    let jam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("jamming/summary.json")).unwrap())
            .unwrap();
    let phis: Vec<f64> =
        jam["samples"].as_array().unwrap().iter().map(|s| s["phi_j"].as_f64().unwrap()).collect();
    let mean = phis.iter().sum::<f64>() / phis.len() as f64;
    let pj = h.phi_j.unwrap();
    assert!((pj.mean - mean).abs() < 1e-12, "headline phi_J {} against {mean}", pj.mean);
    assert!(html.contains(&format!("{mean:.4}")), "report.html lacks phi_J = {mean:.4}");
    // Each peak's grid maximum is the largest mean chi of its rate in ensemble.csv, and the
    // report prints it and the fitted peak as the headline has them.
    let col = |c: &str| header.iter().position(|h| *h == c).unwrap();
    let rows: Vec<Vec<f64>> = ens
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .collect();
    for w in &h.peaks {
        let (phi, chi) = rows
            .iter()
            .filter(|r| r[col("rate")] == w.rate)
            .map(|r| (r[col("phi")], r[col(&w.observable)]))
            .fold((f64::NAN, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        let p = &w.point;
        assert_eq!((p.phi_max, p.chi_max), (phi, chi), "{} at {}", w.observable, w.rate);
        let shown = format!("{}, {:.3} | {:.4} [", p.phi_max, p.chi_max, p.phi_peak);
        assert!(report.contains(&shown), "report.md lacks {shown}");
        let cell = format!("<td>{}, {:.3}</td>", p.phi_max, p.chi_max);
        assert!(html.contains(&cell), "report.html lacks {cell}");
    }
    // Redrawing from the collected data alone works and gives the same headline.
    let again = reproduce::figures_and_report(out, None).unwrap();
    assert_eq!(serde_json::to_string(&again).unwrap(), serde_json::to_string(&*h).unwrap());
    // Without the tasks' series (results/quick keeps summaries only) the redraw still works:
    // the per-rate stress-strain figures are left out, the rest is as it was.
    for t in softshear::sweep::load(&out.join("sweep")).unwrap().tasks {
        std::fs::remove_file(out.join("sweep/tasks").join(&t.name).join("timeseries.csv")).unwrap();
    }
    let bare = reproduce::figures_and_report(out, None).unwrap();
    assert_eq!(
        serde_json::to_string(&bare.peaks).unwrap(),
        serde_json::to_string(&h.peaks).unwrap()
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("figures/fig1b_chi_sigma.png"));
    assert!(!report.contains("fig2_stress_strain_rate_"), "a stress-strain figure without data");
    assert!(bare.finite_size.is_empty() && !report.contains("Finite size (ours)"));
    // A finite-size stage (a sweep over N in `sizes/`) adds its peaks against N to the
    // headline and a section to the report; the paper's scorecard is left as it was.
    let plan = out.join("sizes.toml");
    let tiny = std::fs::read_to_string("tests/sweeps/tiny.toml").unwrap();
    let sizes = tiny
        .replace("\"system.n\" = 64\n", "")
        .replace("[grid]\n", "[grid]\n\"system.n\" = [64, 96]\n")
        .replace("[0.60, 0.66]", "[0.60, 0.63, 0.66]")
        .replace("[1e-2, 3e-3]", "[1e-2]");
    std::fs::write(&plan, sizes).unwrap();
    let sdir = out.join(reproduce::SIZES);
    softshear::sweep::create(&plan, &sdir).unwrap();
    let none = AtomicBool::new(false);
    assert_eq!(softshear::sweep::run_local(&sdir, 2, &none, &|_| {}).unwrap().done, 12);
    let with = reproduce::figures_and_report(out, None).unwrap();
    let widom = softshear::sweep::collect::collect(&sdir).unwrap().widom;
    assert_eq!(widom.len(), 4, "a curve per N and observable");
    let rows = softshear::sweep::finite_size::rows(&widom);
    assert_eq!(
        serde_json::to_value(&with.finite_size).unwrap(),
        serde_json::to_value(&rows).unwrap()
    );
    assert_eq!(
        serde_json::to_string(&with.scorecard).unwrap(),
        serde_json::to_string(&bare.scorecard).unwrap()
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Finite size (ours)") && report.contains("12 of 12 tasks finished"));
    if rows.is_empty() {
        assert!(report.contains("No curve has interior peaks at two N yet."));
    } else {
        assert!(report.contains("figures/finite_size_chi.png"));
        for r in &rows {
            assert!(report.contains(r.height.text()), "{r:?}");
        }
    }
}

#[test]
fn a_refine_file_adds_its_points_to_the_reproductions_sweep_and_keeps_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path();
    reproduce_tiny(out);
    let summary = out.join("sweep/tasks/rate=0.001_phi=0.62_seed=1/summary.json");
    let before = std::fs::metadata(&summary).unwrap().modified().unwrap();
    // One more phi at the slow rate (both seeds from the preset's grid).
    std::fs::write(
        out.join(reproduce::REFINE),
        "[[extra]]\n\"shear.rate\" = [1e-3]\n\"system.phi\" = [0.63]\n",
    )
    .unwrap();
    let h = reproduce_tiny(out);
    let table = softshear::sweep::load(&out.join("sweep")).unwrap();
    assert_eq!(table.tasks.len(), 12 + 2);
    assert!(out.join("sweep/tasks/rate=0.001_phi=0.63_seed=2/summary.json").exists());
    // The finished tasks were not run again, and the new point is in the ensemble.
    assert_eq!(std::fs::metadata(&summary).unwrap().modified().unwrap(), before);
    let ens = std::fs::read_to_string(out.join("sweep/collect/ensemble.csv")).unwrap();
    assert_eq!(ens.lines().count(), 1 + 7);
    assert!(h.peaks.iter().any(|w| w.rate == 1e-3));
}

/// The tiny preset reproduced into `out`, stopped as SIGINT would stop it (the flag set) when
/// the progress message starting with `at` arrives: whether it ended interrupted.
fn reproduce_tiny_stopped_at(out: &std::path::Path, at: &str) -> bool {
    let stop = AtomicBool::new(false);
    let progress = |m: &str| {
        if m.starts_with(at) {
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        }
    };
    let st = Stages { jobs: 2, stop: &stop, progress: &progress, beside: None };
    match reproduce::reproduce(&reproduce::plan(Preset::Tiny), out, &st).unwrap() {
        Done::Finished(_) => false,
        Done::Interrupted => true,
    }
}

#[test]
fn an_interrupted_reproduction_resumes_to_the_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    let h = reproduce_tiny(&whole);
    // Stopped in the sweep (after its third task), at the start of the AQS stage and of the
    // jamming stage, each time resumed by the same command, then run to the end.
    let cut = tmp.path().join("cut");
    for at in ["sweep: 3/", "AQS", "jamming point"] {
        assert!(reproduce_tiny_stopped_at(&cut, at), "not interrupted at {at}");
    }
    let again = reproduce_tiny(&cut);
    assert_eq!(serde_json::to_string(&again).unwrap(), serde_json::to_string(&*h).unwrap());
    // The data behind it, file by file: the ensemble, every task's series, the AQS curve.
    let mut files = vec!["sweep/collect/ensemble.csv".to_string(), "aqs/aqs.csv".to_string()];
    for t in softshear::sweep::load(&whole.join("sweep")).unwrap().tasks {
        files.push(format!("sweep/tasks/{}/timeseries.csv", t.name));
    }
    for f in &files {
        let a = std::fs::read(whole.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert_eq!(a, std::fs::read(cut.join(f)).unwrap(), "{f}");
    }
}

/// The tiny 2D preset to the end: every stage runs disks, the claims are judged against the 2D
/// reference (phi_J 0.843, z_nr near 4), and with the 3D reproduction beside it the scorecard
/// has a column of the 3D verdicts, claim by claim.
#[test]
fn the_2d_preset_reproduces_disks_and_sets_the_3d_verdicts_beside_its_own() {
    let tmp = tempfile::tempdir().unwrap();
    let (d3, d2) = (tmp.path().join("3d"), tmp.path().join("2d"));
    let h3 = reproduce_tiny(&d3);
    let h2 = reproduce_preset(Preset::Tiny2d, &d2, Some(&d3));
    assert_eq!((h3.reference.dimension, h2.reference.dimension), (3, 2));
    for t in softshear::sweep::load(&d2.join("sweep")).unwrap().tasks {
        assert_eq!(t.config.system.dimension, 2, "{}", t.name);
        let final_xyz =
            std::fs::read_to_string(d2.join("sweep/tasks").join(&t.name).join("final.xyz"))
                .unwrap();
        assert!(final_xyz.contains("pbc=\"T T F\""), "{} not written as 2D", t.name);
    }
    for stage in ["aqs", "jamming"] {
        let c = std::fs::read_to_string(d2.join(stage).join("config.toml")).unwrap();
        assert!(c.contains("dimension = 2"), "{stage} not 2D");
    }
    // Disks jam near 0.84 (results/jamming2d_n256), far above spheres; contacts near 2d = 4.
    let pj = h2.phi_j.unwrap().mean;
    assert!((0.80..0.87).contains(&pj), "2D phi_J {pj}");
    let ens = std::fs::read_to_string(d2.join("sweep/collect/ensemble.csv")).unwrap();
    assert_eq!(ens.lines().count(), 1 + 6);
    let keys: Vec<&str> = h2.scorecard.iter().map(|c| c.key.as_str()).collect();
    assert_eq!(keys, softshear::reproduce::scorecard::KEYS.to_vec());
    let phi_j = h2.scorecard.iter().find(|c| c.key == "phi_j").unwrap();
    assert!(phi_j.claim.contains("0.843") && phi_j.criterion.contains("2D"), "{}", phi_j.claim);
    let iso = h2.scorecard.iter().find(|c| c.key == "isostatic").unwrap();
    assert!(iso.criterion.contains("3.99–4.1"), "{}", iso.criterion);
    let report = std::fs::read_to_string(d2.join("report.md")).unwrap();
    assert!(report.contains("| verdict (2D) | "), "no 2D verdict column");
    assert!(report.contains(&format!("{} (3D) |\n", d3.display())), "no 3D column");
    for (c2, c3) in h2.scorecard.iter().zip(&h3.scorecard) {
        let line = report
            .lines()
            .find(|l| l.starts_with(&format!("| {} |", c2.claim.replace('|', "\\|"))))
            .unwrap();
        assert!(
            line.trim_end().ends_with(&format!(
                "**{}**{} |",
                c3.verdict.text(),
                if c3.reason.is_empty() { String::new() } else { format!(": {}", c3.reason) }
            )),
            "{line}"
        );
    }
}

/// A headline written before the claims had keys (results/quick's, session 10) still lines up
/// claim by claim.
#[test]
fn the_committed_quick_headline_sets_its_verdicts_beside_by_position() {
    let text = std::fs::read_to_string("results/quick/headline.json").unwrap();
    let mut h: reproduce::Headline = serde_json::from_str(&text).unwrap();
    assert!(h.scorecard.iter().all(|c| c.key.is_empty()));
    reproduce::scorecard::key_unkeyed(&mut h.scorecard);
    let by = |k: &str| h.scorecard.iter().find(|c| c.key == k).unwrap().claim.clone();
    assert!(by("phi_j").starts_with("phi_J ≈ 0.6461"));
    assert!(by("hb_exponent").starts_with("Herschel-Bulkley"));
    assert!(by("no_peak_fast").starts_with("No chi_sigma peak in [0.62, 0.65]"));
    assert!(by("chi_z_still_moves").starts_with("chi_z peak still moves"));
    // A partial list is not guessed at.
    let mut short = h.scorecard[..16].to_vec();
    short.iter_mut().for_each(|c| c.key.clear());
    reproduce::scorecard::key_unkeyed(&mut short);
    assert!(short.iter().all(|c| c.key.is_empty()));
}
