//! The report: `report.md`, and `report.html`, the same Markdown rendered by pulldown-cmark into
//! one self-contained page (every figure inline in its section as a data URI).

use super::data::Data;
use super::figures::{est, Figure};
use super::headline::Headline;
use super::plan::PAPER_HB_N;
use super::scorecard::Claim;
use crate::error::Error;
use std::fmt::Write as _;
use std::path::Path;

/// Report sections with figures, in order, and their headings.
const SECTIONS: [(&str, &str); 11] = [
    ("Fig. 1", "Fig. 1: stress and its susceptibility"),
    ("Fig. 2", "Fig. 2: stress-strain curves"),
    ("Fig. 3", "Fig. 3: Widom lines"),
    ("Fig. 4", "Fig. 4: contact number and its susceptibility"),
    ("Fig. A1", "Fig. A1: flow curve and Herschel-Bulkley"),
    ("Fig. A2", "Fig. A2: the jamming point"),
    ("Fig. A3", "Fig. A3: stress-strain curves, linear"),
    ("Fig. A4", "Fig. A4: stress distributions"),
    ("Fig. A5", "Fig. A5: the mean-field Ising model"),
    ("Beyond", "Beyond the paper: the velocity-correlation length"),
    ("Finite size", "Beyond the paper: the peaks against N"),
];

fn fnum(v: f64) -> String {
    format!("{v:.4e}")
}

/// Another reproduction's verdicts, set beside this one's in the scorecard (a 3D run beside a
/// 2D one, or the reverse): its label and its headline.
pub struct Beside {
    pub label: String,
    pub headline: Headline,
}

impl Beside {
    /// `headline` under `label`, its claims keyed when it predates keys
    /// ([`super::scorecard::key_unkeyed`]) so that they match this run's row by row.
    pub fn new(label: impl Into<String>, mut headline: Headline) -> Self {
        super::scorecard::key_unkeyed(&mut headline.scorecard);
        Beside { label: label.into(), headline }
    }
}

fn verdict_cell(c: &Claim) -> String {
    let why = if c.reason.is_empty() { String::new() } else { format!(": {}", c.reason) };
    format!("**{}**{why}", c.verdict.text())
}

/// The claims scorecard (docs/model.md §9), one row per claim; with `beside`, a column of the
/// other reproduction's verdict on the same claim (matched by key).
fn scorecard_table(md: &mut String, h: &Headline, beside: Option<&Beside>) {
    let _ = writeln!(md, "\n## Claims scorecard\n");
    let _ = writeln!(md, "Each of the paper's claims (docs/model.md §9, §10) against the data of this run; the verdicts are computed, not written. Peak positions are parabola fits in log chi with central 90 % bootstrap intervals over samples.\n");
    let dim = h.reference.dimension;
    match beside {
        Some(b) => {
            let _ = writeln!(
                md,
                "The last column is the verdict of {} ({}D) on the same claim, with the same criterion on its own data.\n",
                b.label, b.headline.reference.dimension
            );
            let _ = writeln!(
                md,
                "| claim | measured | criterion | verdict ({dim}D) | {} ({}D) |\n|---|---|---|---|---|",
                b.label, b.headline.reference.dimension
            );
        }
        None => {
            let _ = writeln!(
                md,
                "| claim | measured | criterion | verdict ({dim}D) |\n|---|---|---|---|"
            );
        }
    }
    // A '|' inside a cell would end it.
    let cell = |s: &str| s.replace('|', "\\|");
    for c in &h.scorecard {
        let other = beside.map(|b| {
            b.headline
                .scorecard
                .iter()
                .find(|o| !c.key.is_empty() && o.key == c.key)
                .map_or(" no such claim |".into(), |o| format!(" {} |", verdict_cell(o)))
        });
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |{}",
            cell(&c.claim),
            cell(&c.measured),
            cell(&c.criterion),
            verdict_cell(c),
            other.unwrap_or_default()
        );
    }
}

/// The fitted susceptibility peaks with their bootstrap intervals.
fn peaks_table(md: &mut String, h: &Headline) {
    let _ = writeln!(md, "\n## Peaks of the susceptibilities\n");
    let _ = writeln!(md, "| observable | rate | grid max (phi, chi) | fitted peak phi [90 % bootstrap] | 5-point, spline | union of the estimators' intervals | height [90 % bootstrap] | 90 % range | P(interior) |\n|---|---|---|---|---|---|---|---|---|");
    for w in &h.peaks {
        let p = &w.point;
        let _ = writeln!(
            md,
            "| {} | {:e} | {}, {:.3} | {:.4} [{:.4}, {:.4}] | {:.4}, {:.4} | {:.4}–{:.4} | {:.3} [{:.3}, {:.3}] | {:.4}–{:.4} | {:.2}{} |",
            w.observable,
            w.rate,
            p.phi_max,
            p.chi_max,
            p.phi_peak,
            p.phi_peak_ci[0],
            p.phi_peak_ci[1],
            p.phi_estimates[1],
            p.phi_estimates[2],
            p.phi_union[0],
            p.phi_union[1],
            p.chi_peak,
            p.chi_peak_ci[0],
            p.chi_peak_ci[1],
            p.phi_lo,
            p.phi_hi,
            p.p_interior,
            if p.at_edge { " (grid maximum on the edge)" } else { "" }
        );
    }
}

/// Whether the grid resolves each slow-rate peak, and the sweep lines that would refine it.
fn refinement_table(md: &mut String, h: &Headline) {
    if h.refinements.is_empty() {
        return;
    }
    let _ = writeln!(md, "\n## Peak resolution (rates <= 1e-4)\n");
    let _ = writeln!(md, "A peak is resolved when it is interior (bootstrap P >= 0.9) and its position's 90 % interval is no wider than the grid spacing around the grid maximum; otherwise the points to add are listed.\n");
    let _ = writeln!(md, "| rate | observable | 90 % interval | spacing | resolved | add phi |\n|---|---|---|---|---|---|");
    for r in &h.refinements {
        let add = r.add.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(", ");
        let _ = writeln!(
            md,
            "| {:e} | {} | {:.4}–{:.4} | {:.4} | {}: {} | {} |",
            r.rate,
            r.observable,
            r.interval[0],
            r.interval[1],
            r.spacing,
            if r.resolved { "yes" } else { "no" },
            r.why,
            add
        );
    }
    let extra = super::refine::extra_toml(&h.refinements);
    if !extra.is_empty() {
        let _ = writeln!(md, "\nSaved as `{}` in this directory, these blocks would add the points to the sweep at the next `reproduce` run with the same preset (finished tasks are kept):\n\n```toml\n{}```", super::plan::REFINE, extra);
    }
}

/// The finite-size stage's findings (ours, not the paper's claims): each observable and curve
/// with interior peaks at two N or more, the peak per N and what the height and position do.
fn size_table(md: &mut String, d: &Data, h: &Headline) {
    let Some(sizes) = &d.sizes else { return };
    let _ = writeln!(md, "\n## Finite size (ours)\n");
    let _ = writeln!(
        md,
        "The finite-size stage (`{}/`, {} of {} tasks finished) sweeps N. A height grows when the largest N's union interval lies above the smallest's and above the next largest's, with no step down between disjoint intervals; it saturates when it grew but the two largest N overlap (three N at least); the exponent is the least-squares slope of ln χ against ln N. The position moves when the smallest and largest N's intervals are disjoint. An N whose curve has a point of fewer than {} samples is left out until its seeds have run (with one sample the union is the estimators' spread alone); each N gives the fewest samples at a point of its curve.\n",
        super::data::SIZES,
        sizes.tasks_done,
        sizes.tasks_total,
        crate::sweep::finite_size::MIN_SAMPLES
    );
    if h.finite_size.is_empty() {
        let _ = writeln!(md, "No curve has interior peaks at two N yet.");
        return;
    }
    let _ = writeln!(md, "| observable | curve | N (samples): peak phi [union]; height [union] | height | d ln chi / d ln N | position |\n|---|---|---|---|---|---|");
    for r in &h.finite_size {
        // Every N in ascending order, the left-out ones with their reason.
        let mut cells: Vec<(f64, String)> = r
            .peaks
            .iter()
            .map(|p| {
                let samples = p.samples.map_or(String::new(), |s| format!(" ({s} samples)"));
                let text = format!(
                    "{}{samples}: {:.4} [{:.4}, {:.4}]; {:.1} [{:.1}, {:.1}]",
                    p.n,
                    p.phi_peak,
                    p.phi_union[0],
                    p.phi_union[1],
                    p.chi_peak,
                    p.chi_union[0],
                    p.chi_union[1]
                );
                (p.n, text)
            })
            .chain(r.left_out.iter().map(|(n, why)| (*n, format!("{n}: left out ({why})"))))
            .collect();
        cells.sort_by(|a, b| a.0.total_cmp(&b.0));
        let peaks: Vec<String> = cells.into_iter().map(|c| c.1).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            r.observable,
            r.curve,
            peaks.join("<br>"),
            r.height.text(),
            r.exponent_text(),
            r.position_text()
        );
    }
}

/// The Markdown of the report; `image(name)` gives the source of figure `name`'s picture.
fn markdown(
    d: &Data,
    h: &Headline,
    beside: Option<&Beside>,
    figs: &[Figure],
    image: &dyn Fn(&str) -> String,
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# softshear reproduction report ({:?} preset)\n", d.plan.preset);
    let _ = writeln!(
        md,
        "Oyama, Kawasaki & Saitoh, Front. Phys. 9, 667103 (2021). softshear {}. {} of {} sweep \
         tasks finished.\n",
        env!("CARGO_PKG_VERSION"),
        d.col.tasks_done,
        d.col.tasks_total
    );
    let _ = writeln!(md, "## Reductions from the paper's protocol\n");
    for r in &d.plan.reductions {
        let _ = writeln!(md, "- {r}");
    }
    scorecard_table(&mut md, h, beside);
    let _ = writeln!(md, "\n## Headline numbers\n\n| quantity | measured | paper |\n|---|---|---|");
    let _ = writeln!(
        md,
        "| phi_J (sheared, pressure-controlled AQS) | {} | {} ({}) |",
        est(&h.phi_j),
        h.reference.phi_j,
        h.reference.phi_j_source
    );
    let _ = writeln!(
        md,
        "| phi_J isotropic (no shear) | {} | below the sheared value (O'Hern: 0.639) |",
        est(&h.phi_j_isotropic)
    );
    let _ = writeln!(
        md,
        "| sigma_Y (AQS, phi = {}) | {} | ~1e-4 (order of magnitude) |",
        d.plan.aqs.system.phi,
        h.sigma_y.map_or("n/a".into(), |e| format!("{:.3e} ± {:.1e}", e.mean, e.se))
    );
    for (name, f) in
        [("HB exponent n, sigma_Y from AQS", &h.hb_fixed), ("HB exponent n, all free", &h.hb_free)]
    {
        let _ = writeln!(
            md,
            "| {name} | {} | {PAPER_HB_N} |",
            f.as_ref().map_or("n/a".into(), |f| format!(
                "{:.3} ± {:.3} (chi2/dof {:.1}/{})",
                f.n, f.n_err, f.chi2, f.dof
            ))
        );
    }
    peaks_table(&mut md, h);
    refinement_table(&mut md, h);
    size_table(&mut md, d, h);
    let _ = writeln!(md, "\nLowest phi, Newtonian (sigma/rate constant) vs Bagnold (sigma/rate² constant):\n\n| rate | sigma/rate | sigma/rate² |\n|---|---|---|");
    for (g, a, b) in &h.low_phi_scaling {
        let _ = writeln!(md, "| {g:e} | {} | {} |", fnum(*a), fnum(*b));
    }
    for (section, heading) in SECTIONS {
        let here: Vec<&Figure> = figs.iter().filter(|f| f.section == section).collect();
        if here.is_empty() {
            continue;
        }
        let _ = writeln!(md, "\n## {heading}\n");
        for f in here {
            let _ = writeln!(
                md,
                "### {}\n\n![{}]({})\n\n[SVG](figures/{}.svg)\n",
                f.caption,
                f.caption,
                image(&f.name),
                f.name
            );
        }
    }
    let _ = writeln!(md, "## Tables\n\n- [ensemble.csv](sweep/collect/ensemble.csv): {} points\n- [widom.csv](sweep/collect/widom.csv)\n- [pdf.csv](sweep/collect/pdf.csv)\n- [aqs.csv](aqs/aqs.csv), [phi_gamma.csv](jamming/phi_gamma.csv)\n- [plan.json](plan.json) and each task's `config.toml`/`summary.json` under `sweep/tasks/`\n", d.col.ensemble.len());
    let _ = writeln!(md, "## Ensemble table\n\n| phi | rate | samples | ⟨sigma_el⟩ | chi_sigma | ⟨z⟩ | chi_z |\n|---|---|---|---|---|---|---|");
    for r in &d.col.ensemble {
        let _ = writeln!(
            md,
            "| {} | {:e} | {} | {} ± {:.1e} | {:.3} ± {:.3} | {:.4} ± {:.4} | {:.3} ± {:.3} |",
            r.phi,
            r.rate,
            r.samples,
            fnum(r.sigma_el.mean),
            r.sigma_el.se,
            r.chi_sigma.mean,
            r.chi_sigma.se,
            r.z.mean,
            r.z.se,
            r.chi_z.mean,
            r.chi_z.se
        );
    }
    md
}

const STYLE: &str = "body{font-family:sans-serif;max-width:960px;margin:auto;padding:0 1em;line-height:1.4}\
table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #bbb;padding:3px 6px}\
th{background:#eee}img{max-width:100%}h3{font-size:105%}";

/// Write `report.md` (figures linked) and `report.html` (figures inline).
pub fn write(
    out: &Path,
    d: &Data,
    h: &Headline,
    beside: Option<&Beside>,
    figs: &[Figure],
) -> Result<(), Error> {
    let md = markdown(d, h, beside, figs, &|name| format!("figures/{name}.png"));
    crate::io::write_atomic(&out.join("report.md"), md.as_bytes())?;
    use base64::Engine as _;
    let mut pngs = std::collections::BTreeMap::new();
    for f in figs {
        let p = out.join("figures").join(format!("{}.png", f.name));
        let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
        pngs.insert(f.name.clone(), base64::engine::general_purpose::STANDARD.encode(bytes));
    }
    let inline =
        markdown(d, h, beside, figs, &|name| format!("data:image/png;base64,{}", pngs[name]));
    let mut opts = pulldown_cmark::Options::empty();
    opts.insert(pulldown_cmark::Options::ENABLE_TABLES);
    let mut body = String::new();
    pulldown_cmark::html::push_html(&mut body, pulldown_cmark::Parser::new_ext(&inline, opts));
    let html = format!(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>softshear report</title>\
         <style>{STYLE}</style></head><body>\n{body}</body></html>\n"
    );
    crate::io::write_atomic(&out.join("report.html"), html.as_bytes())
}
