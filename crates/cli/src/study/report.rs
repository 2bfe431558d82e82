//! The study's report: `DIR/report/index.html` and `report.md`, the figures beside them, and
//! the table of the paper's quantitative claims (docs/physics.md §8) against our numbers.
//!
//! Only finished points are used. A figure whose data are missing is left out with a note;
//! nothing is interpolated or invented.

use super::{DiskState, Point, Study, StudyState, disk_state, point_paths, read_json};
use crate::collide::{CollideReport, ModelArgs};
use crate::output::atomic_write;
use dem_analysis::plot::{Figure, LegendPosition, Series, SeriesKind, write_figure};
use dem_analysis::theory::{RegimeTheory, log_space};
use dem_scenario::csv_lines::CsvLines;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub mod compare;

const TWO_SEVENTHS: f64 = 2.0 / 7.0;

/// A CSV file: header and rows.
struct Csv {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Csv {
    /// The header (line 1) and the rows (the lines after it, empty ones left out) of the file at
    /// `path`, fields as written (no quoting); `None` if it is empty, unreadable, not UTF-8 text
    /// or has a line longer than [`dem_analysis::dump::MAX_LINE_BYTES`].
    fn read(path: &Path) -> Option<Csv> {
        let mut lines = CsvLines::new(std::fs::File::open(path).ok()?);
        let header = lines.header().ok()??;
        let mut rows = Vec::new();
        while let Some((_, fields)) = lines.next_record().ok()? {
            if fields != [""] {
                rows.push(fields.into_iter().map(str::to_string).collect());
            }
        }
        Some(Csv { header, rows })
    }
    fn idx(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
    fn col(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.idx(name)?;
        Some(self.rows.iter().map(|r| r.get(k).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)).collect())
    }
}

/// A finished point's analysis outputs.
struct Data<'a> {
    point: &'a Point,
    summary: Value,
    profiles: Option<Csv>,
    distributions: Option<Csv>,
    collisions: Option<Csv>,
    /// The run's own summary.json (in-run collision tracking with force-history regimes).
    run_summary: Option<Value>,
}

impl Data<'_> {
    /// Fraction of the binary collisions tracked in the run that are in `regime`.
    fn regime_fraction(&self, regime: &str) -> Option<f64> {
        let c = self.run_summary.as_ref()?.get("collisions")?;
        let f = c.get("regime_fractions")?.get(regime).and_then(Value::as_f64).unwrap_or(0.0);
        (c.get("n_binary")?.as_u64()? > 0).then_some(f)
    }
    fn num(&self, key: &str) -> Option<f64> {
        self.summary.get(key).and_then(Value::as_f64).filter(|v| v.is_finite())
    }
    /// (value, error); the error is NaN when null.
    fn val(&self, key: &str) -> Option<(f64, f64)> {
        Some((self.num(key)?, self.num(&format!("{key}_err")).unwrap_or(f64::NAN)))
    }
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-3
}

struct Section {
    title: String,
    text: Vec<String>,
    figures: Vec<(String, String)>,
}

impl Section {
    fn new(title: &str) -> Self {
        Section { title: title.into(), text: Vec::new(), figures: Vec::new() }
    }
}

struct Claim {
    claim: String,
    paper: String,
    ours: String,
    verdict: String,
}

fn claim(c: &str, paper: &str, ours: String, verdict: String) -> Claim {
    Claim { claim: c.into(), paper: paper.into(), ours, verdict }
}

fn not_measured(c: &str, paper: &str, why: &str) -> Claim {
    claim(c, paper, "not measured yet".into(), why.into())
}

/// "reproduced" when |ours − paper| ≤ max(2σ, tol·|paper|), else "differs by …".
fn verdict(ours: f64, err: f64, paper: f64, tol: f64) -> String {
    let d = ours - paper;
    let two_sigma = if err.is_finite() { 2.0 * err } else { 0.0 };
    let rel =
        if paper != 0.0 { format!(" ({:+.0} % of the paper's value)", 100.0 * d / paper.abs()) } else { String::new() };
    if d.abs() <= tol * paper.abs() {
        format!("reproduced (differs by {d:+.3}{rel}, within {:.0} %)", 100.0 * tol)
    } else if d.abs() <= two_sigma && two_sigma < 0.5 * paper.abs() {
        format!("reproduced (differs by {d:+.3}{rel}, within 2 sigma = {two_sigma:.3})")
    } else if d.abs() <= two_sigma {
        format!("inconclusive: differs by {d:+.3}{rel}, but 2 sigma = {two_sigma:.3} is too large to tell")
    } else {
        format!("differs by {d:+.3}{rel}")
    }
}

/// The paper's "% difference between κ = 3/4 and 2/7" of a quantity whose values are `a ± ea`
/// at κ = 2/7 and `b ± eb` at κ = 3/4, read both ways: `[100 (a − b)/a, 100 (a − b)/b]`
/// (relative to κ = 2/7, relative to κ = 3/4), each with its error propagated (independent
/// errors).
fn differences((a, ea): (f64, f64), (b, eb): (f64, f64)) -> [(f64, f64); 2] {
    let rel_two_sevenths = (100.0 * (a - b) / a, 100.0 * ((eb / a).powi(2) + (b * ea / (a * a)).powi(2)).sqrt());
    let rel_three_quarters = (100.0 * (a - b) / b, 100.0 * ((ea / b).powi(2) + (a * eb / (b * b)).powi(2)).sqrt());
    [rel_two_sevenths, rel_three_quarters]
}

/// The paper's two claims at μ = 0.5, KE_T differing by 30 % and KE_R by 52 % between κ = 3/4
/// and 2/7, against `ke_t` and `ke_r` ([`differences`]: relative to 2/7, relative to 3/4). A
/// convention is adopted only if both claims fit it within 2σ; otherwise both are shown and
/// the claims judged under each.
fn convention_claims(ke_t: [(f64, f64); 2], ke_r: [(f64, f64); 2]) -> Vec<Claim> {
    const NAMES: [&str; 2] = ["κ = 2/7", "κ = 3/4"];
    let fits = |c: usize| {
        [(ke_t[c], 30.0), (ke_r[c], 52.0)]
            .iter()
            .all(|&((d, e), paper): &((f64, f64), f64)| e.is_finite() && (d - paper).abs() <= 2.0 * e)
    };
    let fitting: Vec<usize> = (0..2).filter(|&c| fits(c)).collect();
    [("KE_T", 30.0, ke_t), ("KE_R", 52.0, ke_r)]
        .iter()
        .map(|&(label, paper, d)| {
            let c = format!("{label} difference between κ = 3/4 and 2/7 at μ = 0.5");
            let ours = format!(
                "relative to {}: {} %; relative to {}: {} %",
                NAMES[0],
                pm(d[0].0, d[0].1),
                NAMES[1],
                pm(d[1].0, d[1].1)
            );
            let v = match fitting.as_slice() {
                [one] => format!(
                    "consistent with the reading relative to {} (both claims fit it within 2σ, not the other), adopted: {}; relative to {}: {}",
                    NAMES[*one],
                    verdict(d[*one].0, d[*one].1, paper, 0.10),
                    NAMES[1 - *one],
                    verdict(d[1 - *one].0, d[1 - *one].1, paper, 0.10)
                ),
                [_, _] => format!(
                    "both conventions fit both claims within 2σ (none adopted): relative to {}: {}; relative to {}: {}",
                    NAMES[0],
                    verdict(d[0].0, d[0].1, paper, 0.10),
                    NAMES[1],
                    verdict(d[1].0, d[1].1, paper, 0.10)
                ),
                _ => format!(
                    "no convention fits both claims within 2σ (none adopted): relative to {}: {}; relative to {}: {}",
                    NAMES[0],
                    verdict(d[0].0, d[0].1, paper, 0.10),
                    NAMES[1],
                    verdict(d[1].0, d[1].1, paper, 0.10)
                ),
            };
            claim(&c, &format!("{paper} %"), ours, v)
        })
        .collect()
}

fn pm(v: f64, e: f64) -> String {
    if e.is_finite() { format!("{v:.4} ± {e:.4}") } else { format!("{v:.4} (no error: too few blocks)") }
}

/// Error bars as one line series broken by NaN points.
fn error_bars(points: &[(f64, f64, f64)], color: usize) -> Series {
    let mut v = Vec::new();
    for &(x, y, e) in points {
        if e.is_finite() && e > 0.0 {
            v.push((x, y - e));
            v.push((x, y + e));
            v.push((f64::NAN, f64::NAN));
        }
    }
    Series::line("", v).with_color(color)
}

fn kappa_label(k: f64) -> String {
    if near(k, TWO_SEVENTHS) { "kappa = 2/7".into() } else { format!("kappa = {k}") }
}

/// A figure into the report directory; on error a note instead.
fn draw(fig: Figure, dir: &Path, name: &str, caption: &str, section: &mut Section) {
    match write_figure(&fig, &dir.join(name)) {
        Ok(_) => section.figures.push((format!("{name}.png"), caption.into())),
        Err(e) => section.text.push(format!("Figure `{name}` could not be drawn: {e}")),
    }
}

fn model_args(kappa: f64, mu: f64) -> ModelArgs {
    #[derive(clap::Parser)]
    struct W {
        #[command(flatten)]
        m: ModelArgs,
    }
    use clap::Parser as _;
    let k = format!("{kappa}");
    let m = format!("{mu}");
    W::try_parse_from(["dem", "--kappa", k.as_str(), "--mu", m.as_str()]).map(|w| w.m).unwrap_or_else(|e| {
        // The arguments are numbers: this cannot fail.
        panic!("internal error building collide options: {e}")
    })
}

/// The value of μ used for "at μ = 0.5" figures: 0.5 when present, else the largest.
fn main_mu(study: &Study) -> Option<f64> {
    study.mus.iter().copied().find(|&m| near(m, 0.5)).or_else(|| study.mus.iter().copied().reduce(f64::max))
}

/// The paper's figure of the tangential force and the Coulomb limit against time for three
/// binary collisions (κ = 3/4, μ = 0.5, ψ₁ = 5, 1.5, 0.5: gross sliding, intermediate, near
/// normal), from `dem collide`'s force histories (also written as CSV).
fn force_history_section(out: &Path) -> Result<Section, String> {
    let mut s = Section::new("Tangential force against time, κ = 3/4, μ = 0.5 (dem collide --psi1 ... --history)");
    let a = model_args(0.75, 0.5);
    for psi1 in [5.0, 1.5, 0.5] {
        let label = format!("{psi1}").replace('.', "p");
        match crate::collide::collide_once(&a, crate::collide::Impact::Psi1(psi1)) {
            Ok((report, history)) if !history.is_empty() => {
                let csv = out.join(format!("force_history_psi1_{label}.csv"));
                atomic_write(&csv, crate::collide::history_csv(&history).as_bytes()).map_err(|e| e.to_string())?;
                let t0 = history[0].time;
                let t_end = history[history.len() - 1].time - t0;
                let scale = if t_end > 0.0 { 1.0 / t_end } else { 1.0 };
                let ft: Vec<(f64, f64)> = history.iter().map(|h| ((h.time - t0) * scale, h.tangential_force)).collect();
                let limit: Vec<(f64, f64)> =
                    history.iter().map(|h| ((h.time - t0) * scale, h.friction_limit)).collect();
                let fig = Figure {
                    title: format!("psi1 = {psi1}: f_t and mu |f_n| (regime {})", report.regime),
                    x_label: "t / contact duration".into(),
                    y_label: "force (m g)".into(),
                    series: vec![
                        Series::line("f_t", ft).with_color(0),
                        Series::dashed("mu |f_n|", limit).with_color(1),
                    ],
                    legend: LegendPosition::UpperRight,
                    ..Figure::default()
                };
                draw(
                    fig,
                    out,
                    &format!("force_history_psi1_{label}"),
                    &format!(
                        "ψ₁ = {psi1}: f_t (along minus the initial slip) and μ|f_n| through the contact; β = {:.3}, regime {}",
                        report.beta, report.regime
                    ),
                    &mut s,
                );
            }
            Ok(_) => s.text.push(format!("ψ₁ = {psi1}: no force history recorded.")),
            Err(e) => s.text.push(format!("ψ₁ = {psi1}: {e}")),
        }
    }
    Ok(s)
}

/// Writes the report; returns the path of index.html.
pub fn write_report(dir: &Path, study: &Study, quiet: bool) -> Result<PathBuf, String> {
    let out = dir.join("report");
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let window = study.file.collision_window.as_ref().is_some_and(|w| w.steps > 0);
    let state: StudyState =
        read_json(&dir.join("study.json")).and_then(|v| serde_json::from_value(v).ok()).unwrap_or_default();
    let mut data: Vec<Data> = Vec::new();
    let mut status_rows = Vec::new();
    for p in &study.points {
        let paths = point_paths(dir, &p.name);
        let st = disk_state(&paths.run, window);
        let recorded = state.points.iter().find(|s| s.name == p.name);
        let (status, error) = match &st {
            DiskState::Finished => ("finished".to_string(), String::new()),
            DiskState::Failed(e) => ("failed".into(), e.clone()),
            DiskState::NeedsAnalysis => ("run completed, not analysed".into(), String::new()),
            DiskState::Resumable => ("interrupted (checkpoint)".into(), String::new()),
            DiskState::Fresh => match recorded.filter(|r| r.status == "failed") {
                Some(r) => ("failed".into(), r.error.clone().unwrap_or_default()),
                None => ("not run".into(), String::new()),
            },
        };
        status_rows.push((p.name.clone(), p.kappa, p.mu, status, error));
        if st != DiskState::Finished {
            continue;
        }
        let a = paths.run.join("analysis");
        let Some(summary) = read_json(&a.join("summary.json")) else { continue };
        let c = if window { paths.run.join("analysis-collisions") } else { a.clone() };
        data.push(Data {
            point: p,
            summary,
            profiles: Csv::read(&a.join("profiles.csv")),
            distributions: Csv::read(&a.join("distributions.csv")),
            // The run's own in-run records (exact pre/post states, force-history regimes) when it
            // has them; else those detected in its dumps.
            collisions: Csv::read(&paths.run.join("collisions.csv")).or_else(|| Csv::read(&c.join("collisions.csv"))),
            run_summary: read_json(&paths.run.join("summary.json")),
        });
    }
    // The figures and claims of the κ study are the reference model's (the first of
    // `models`); the others are compared with it in sections of their own.
    let reference = study.models.first().map(String::as_str).unwrap_or(super::LSD);
    let get = |kappa: f64, mu: f64| {
        data.iter().find(|d| d.point.model == reference && near(d.point.kappa, kappa) && near(d.point.mu, mu))
    };
    let mut sections = Vec::new();
    let mut claims = Vec::new();

    // Kinetic energies against mu.
    let mut s = Section::new("Kinetic energies against μ");
    for (key, label) in [("ke_t", "KE_T"), ("ke_r", "KE_R")] {
        let mut series = Vec::new();
        for (c, &k) in study.kappas.iter().enumerate() {
            let pts: Vec<(f64, f64, f64)> =
                study.mus.iter().filter_map(|&m| get(k, m).and_then(|d| d.val(key)).map(|(v, e)| (m, v, e))).collect();
            if pts.is_empty() {
                continue;
            }
            series.push(
                Series::new(kappa_label(k), SeriesKind::LineAndMarkers, pts.iter().map(|p| (p.0, p.1)).collect())
                    .with_color(c),
            );
            series.push(error_bars(&pts, c));
        }
        if series.is_empty() {
            s.text.push(format!("{label} against μ: no finished point has `{key}`: figure left out."));
            continue;
        }
        let fig = Figure {
            title: format!("{label} (height average, seed's definition) against mu"),
            x_label: "mu".into(),
            y_label: format!("{label} (m u_b^2 per particle)"),
            series,
            legend: LegendPosition::UpperLeft,
            ..Figure::default()
        };
        draw(
            fig,
            &out,
            &format!("{key}_mu"),
            &format!("{label} against μ per κ, error bars: block standard errors"),
            &mut s,
        );
    }
    // % difference between 2/7 and 3/4, both readings ([`differences`]).
    let diff = |key: &str, m: f64| -> Option<[(f64, f64); 2]> {
        Some(differences(get(TWO_SEVENTHS, m)?.val(key)?, get(0.75, m)?.val(key)?))
    };
    let mut series = Vec::new();
    for (c, (key, label)) in [("ke_t", "KE_T"), ("ke_r", "KE_R")].iter().enumerate() {
        for (convention, name, kind) in [
            (1, "relative to kappa 3/4", SeriesKind::LineAndMarkers),
            (0, "relative to kappa 2/7", SeriesKind::DashedLine),
        ] {
            let pts: Vec<(f64, f64, f64)> =
                study.mus.iter().filter_map(|&m| diff(key, m).map(|d| (m, d[convention].0, d[convention].1))).collect();
            if !pts.is_empty() {
                series.push(
                    Series::new(format!("{label} {name}"), kind, pts.iter().map(|p| (p.0, p.1)).collect())
                        .with_color(c),
                );
                series.push(error_bars(&pts, c));
            }
        }
    }
    if series.is_empty() {
        s.text.push(
            "% difference between κ = 2/7 and 3/4: needs finished points at both κ for the same μ; left out.".into(),
        );
    } else {
        let fig = Figure {
            title: "100 (KE(kappa 2/7) - KE(kappa 3/4)) / KE(kappa 3/4 or 2/7)".into(),
            x_label: "mu".into(),
            y_label: "difference (%)".into(),
            series,
            legend: LegendPosition::UpperLeft,
            ..Figure::default()
        };
        draw(
            fig,
            &out,
            "ke_difference_mu",
            "% difference of KE_T and KE_R between κ = 2/7 and 3/4, relative to κ = 3/4 (solid) and to κ = 2/7 (dashed)",
            &mut s,
        );
    }
    sections.push(s);
    let mu5 = main_mu(study);
    let at_half = |key: &str| -> Option<[(f64, f64); 2]> {
        let m = mu5.filter(|&m| near(m, 0.5))?;
        Some(differences(get(TWO_SEVENTHS, m)?.val(key)?, get(0.75, m)?.val(key)?))
    };
    match (at_half("ke_t"), at_half("ke_r")) {
        (Some(t), Some(r)) => claims.extend(convention_claims(t, r)),
        _ => {
            for (label, paper) in [("KE_T", 30.0), ("KE_R", 52.0)] {
                let c = format!("{label} difference between κ = 3/4 and 2/7 at μ = 0.5");
                claims.push(not_measured(
                    &c,
                    &format!("{paper} %"),
                    "needs finished points κ = 2/7 and 3/4 at μ = 0.5",
                ));
            }
        }
    }

    // Velocity distributions.
    let mut s = Section::new("Velocity distributions");
    if let Some(m) = mu5 {
        for (stem, comps, title) in [
            ("velocity_distributions", ["vx", "vz"], "V = v/u_b"),
            ("angular_velocity_distributions", ["omegax", "omegaz"], "Omega = d omega/(2 u_b)"),
        ] {
            let mut series = Vec::new();
            for (c, &k) in [TWO_SEVENTHS, 0.75].iter().enumerate() {
                let Some(dist) = get(k, m).and_then(|d| d.distributions.as_ref()) else { continue };
                let (Some(qi), Some(xi), Some(yi)) =
                    (dist.idx("quantity"), dist.idx("bin_center"), dist.idx("density"))
                else {
                    continue;
                };
                for (j, comp) in comps.iter().enumerate() {
                    let pts: Vec<(f64, f64)> = dist
                        .rows
                        .iter()
                        .filter(|r| r.get(qi).map(String::as_str) == Some(*comp))
                        .filter_map(|r| Some((r.get(xi)?.parse().ok()?, r.get(yi)?.parse().ok()?)))
                        .collect();
                    let kind = if j == 0 { SeriesKind::Line } else { SeriesKind::DashedLine };
                    series.push(Series::new(format!("{} {comp}", kappa_label(k)), kind, pts).with_color(c));
                }
            }
            if series.is_empty() {
                s.text.push(format!("{stem}: no finished point at κ = 2/7 or 3/4 with μ = {m}; left out."));
                continue;
            }
            let fig = Figure {
                title: format!("{title}, mu = {m}"),
                x_label: title.split(' ').next().unwrap_or("").into(),
                y_label: "probability density".into(),
                series,
                ..Figure::default()
            };
            draw(
                fig,
                &out,
                stem,
                &format!("distributions for κ = 2/7 and 3/4 at μ = {m} (solid: x, dashed: z)"),
                &mut s,
            );
        }
    }
    sections.push(s);
    for &k in &[TWO_SEVENTHS, 0.75] {
        let c =
            format!("V_z skewness (third central moment), κ = {}, μ = 0.5", if near(k, 0.75) { "3/4" } else { "2/7" });
        match get(k, 0.5).and_then(|d| d.val("skew_vz_paper")) {
            Some((v, e)) => {
                let std = get(k, 0.5).and_then(|d| d.val("skew_vz_std"));
                let ours = match std {
                    Some((s, se)) => format!("{} (standardised m3/m2^1.5: {})", pm(v, e), pm(s, se)),
                    None => pm(v, e),
                };
                claims.push(claim(&c, "2.36", ours, verdict(v, e, 2.36, 0.10)));
                if let Some((sv, se)) = std {
                    let c = c.replace(
                        "(third central moment)",
                        "standardised (m3/m2^1.5, the variant of docs/physics.md §7.5)",
                    );
                    claims.push(claim(&c, "2.36", pm(sv, se), verdict(sv, se, 2.36, 0.10)));
                }
            }
            None => claims.push(not_measured(&c, "2.36", "needs a finished point at this κ and μ = 0.5")),
        }
    }
    for (k, paper) in [(TWO_SEVENTHS, 64.5), (0.75, 71.6)] {
        let c = format!(
            "S_z above S_x, S_y: 100 (S_z - S_xy)/S_xy, κ = {}, μ = 0.5",
            if near(k, 0.75) { "3/4" } else { "2/7" }
        );
        let v = get(k, 0.5).and_then(|d| Some((d.val("s_x")?, d.val("s_y")?, d.val("s_z")?)));
        match v {
            Some(((sx, ex), (sy, ey), (sz, ez))) => {
                let sxy = 0.5 * (sx + sy);
                let exy = 0.5 * (ex * ex + ey * ey).sqrt();
                let d = 100.0 * (sz - sxy) / sxy;
                let e = 100.0 * ((ez / sxy).powi(2) + (sz * exy / (sxy * sxy)).powi(2)).sqrt();
                let alt = 100.0 * (sz - sxy) / sz;
                claims.push(claim(
                    &c,
                    &format!("{paper} %"),
                    format!("{} % (relative to S_z instead: {alt:.1} %)", pm(d, e)),
                    verdict(d, e, paper, 0.10),
                ));
            }
            None => {
                claims.push(not_measured(&c, &format!("{paper} %"), "needs a finished point at this κ and μ = 0.5"))
            }
        }
    }
    {
        let c = "S^Ω_z below S^Ω_x, S^Ω_y: 100 (S^Ω_xy - S^Ω_z)/S^Ω_xy, every κ (at μ = 0.5)";
        let vals: Vec<(f64, f64)> = study
            .kappas
            .iter()
            .filter_map(|&k| {
                let d = get(k, 0.5)?;
                let (x, ex) = d.val("s_omega_x")?;
                let (y, ey) = d.val("s_omega_y")?;
                let (z, ez) = d.val("s_omega_z")?;
                let xy = 0.5 * (x + y);
                let exy = 0.5 * (ex * ex + ey * ey).sqrt();
                Some((100.0 * (xy - z) / xy, 100.0 * ((ez / xy).powi(2) + (z * exy / (xy * xy)).powi(2)).sqrt()))
            })
            .collect();
        if vals.is_empty() {
            claims.push(not_measured(c, "22 %", "needs finished points at μ = 0.5"));
        } else {
            let ours = vals.iter().map(|(v, e)| pm(*v, *e)).collect::<Vec<_>>().join("; ");
            let worst = vals.iter().map(|&(v, e)| verdict(v, e, 22.0, 0.10)).find(|v| v.starts_with("differs"));
            claims.push(claim(
                c,
                "22 %",
                format!("{ours} %"),
                worst.unwrap_or_else(|| "reproduced for every κ".into()),
            ));
        }
    }

    // Profiles.
    let mut s = Section::new("Height profiles");
    let mut near_base: Vec<(f64, f64, f64)> = Vec::new();
    for &m in [0.1, 0.3, 0.5].iter() {
        if !study.mus.iter().any(|&x| near(x, m)) {
            s.text.push(format!("Profiles at μ = {m}: μ = {m} is not in this study."));
            continue;
        }
        for (q, label) in [("phi", "phi"), ("T", "T"), ("T_R", "T_R"), ("p", "p = tr(sigma)/3")] {
            let mut series = Vec::new();
            for (c, &k) in study.kappas.iter().enumerate() {
                let Some(prof) = get(k, m).and_then(|d| d.profiles.as_ref()) else { continue };
                let (Some(h), Some(v), Some(e)) = (prof.col("h"), prof.col(q), prof.col(&format!("{q}_err"))) else {
                    continue;
                };
                let pts: Vec<(f64, f64, f64)> =
                    h.iter().zip(&v).zip(&e).map(|((&h, &v), &e)| (h, v, e)).filter(|p| p.1.is_finite()).collect();
                if q == "T" && near(m, 0.3) {
                    if let Some(&(_, t, te)) = pts.first() {
                        near_base.push((k, t, te));
                    }
                }
                series.push(Series::line(kappa_label(k), pts.iter().map(|p| (p.0, p.1)).collect()).with_color(c));
                series.push(error_bars(&pts, c));
            }
            if series.is_empty() {
                s.text.push(format!("Profile of {q} at μ = {m}: no finished point; left out."));
                continue;
            }
            let fig = Figure {
                title: format!("{label} against height, mu = {m}"),
                x_label: "height above the base h (d)".into(),
                y_label: label.into(),
                series,
                ..Figure::default()
            };
            draw(
                fig,
                &out,
                &format!("profile_{}_mu{m}", q.to_lowercase()),
                &format!("{label} against height at μ = {m}"),
                &mut s,
            );
        }
    }
    sections.push(s);
    {
        let c = "T near the base higher for κ = 2/7 than for the other κ at μ = 0.3 (lowest bin)";
        let two = near_base.iter().find(|p| near(p.0, TWO_SEVENTHS));
        let others: Vec<&(f64, f64, f64)> = near_base.iter().filter(|p| !near(p.0, TWO_SEVENTHS)).collect();
        match (two, others.is_empty()) {
            (Some(&(_, t, te)), false) => {
                let mean = others.iter().map(|p| p.1).sum::<f64>() / others.len() as f64;
                let me = (others.iter().map(|p| p.2 * p.2).sum::<f64>()).sqrt() / others.len() as f64;
                let d = 100.0 * (t - mean) / mean;
                let e = 100.0 * ((te / mean).powi(2) + (t * me / (mean * mean)).powi(2)).sqrt();
                claims.push(claim(c, "about 20 %", format!("{} %", pm(d, e)), verdict(d, e, 20.0, 0.25)));
            }
            _ => {
                claims.push(not_measured(c, "about 20 %", "needs finished points at μ = 0.3 for κ = 2/7 and another κ"))
            }
        }
    }
    // KE_T marginal for kappa >= 0.67; KE_R decreasing with kappa.
    {
        let hi: Vec<f64> = study.kappas.iter().copied().filter(|&k| k >= 0.67).collect();
        let mut spreads = Vec::new();
        let mut mono = (0, 0);
        for &m in &study.mus {
            let ke: Vec<f64> = hi.iter().filter_map(|&k| get(k, m)?.num("ke_t")).collect();
            if ke.len() >= 2 {
                let (lo, up) = ke.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
                spreads.push((m, 100.0 * (up - lo) / lo));
            }
            let mut kr: Vec<(f64, f64)> =
                study.kappas.iter().filter_map(|&k| Some((k, get(k, m)?.num("ke_r")?))).collect();
            kr.sort_by(|a, b| a.0.total_cmp(&b.0));
            if kr.len() >= 2 {
                mono.1 += 1;
                if kr.windows(2).all(|w| w[1].1 < w[0].1) {
                    mono.0 += 1;
                }
            }
        }
        let c = "KE_T marginally affected by κ in 0.67 ≤ κ ≤ 1";
        if spreads.is_empty() {
            claims.push(not_measured(c, "marginal (qualitative)", "needs two finished κ ≥ 0.67 at the same μ"));
        } else {
            let t = spreads.iter().map(|(m, s)| format!("μ {m}: {s:.1} %")).collect::<Vec<_>>().join(", ");
            claims.push(claim(
                c,
                "marginal (qualitative)",
                format!("spread (max-min)/min: {t}"),
                "qualitative: judge from the spread".into(),
            ));
        }
        let c = "KE_R lower for higher κ (at every μ)";
        if mono.1 == 0 {
            claims.push(not_measured(c, "monotone decrease", "needs two finished κ at the same μ"));
        } else {
            let v = if mono.0 == mono.1 { "reproduced" } else { "differs" };
            claims.push(claim(
                c,
                "monotone decrease",
                format!("decreasing at {} of {} μ values", mono.0, mono.1),
                v.into(),
            ));
        }
    }
    // Regime fractions from the in-run tracking of each point's last stage (force histories).
    let mut s = Section::new("Contact regimes (in-run tracking, binary collisions, force-history classification)");
    let regimes = ["gross-sliding", "intermediate", "near-normal", "other"];
    let mut series = Vec::new();
    let (mut decreasing, mut compared) = (0, 0);
    for (c, &k) in study.kappas.iter().enumerate() {
        let pts: Vec<(f64, f64)> = study
            .mus
            .iter()
            .filter_map(|&m| get(k, m).and_then(|d| d.regime_fraction("gross-sliding")).map(|f| (m, f)))
            .collect();
        if pts.len() >= 2 {
            compared += 1;
            if pts.windows(2).all(|w| w[1].1 <= w[0].1) {
                decreasing += 1;
            }
        }
        let table: Vec<String> = study
            .mus
            .iter()
            .filter_map(|&m| {
                let d = get(k, m)?;
                let cells: Vec<String> =
                    regimes.iter().map(|r| format!("{r} {:.3}", d.regime_fraction(r).unwrap_or(f64::NAN))).collect();
                Some(format!("{}, μ = {m}: {}", kappa_label(k), cells.join(", ")))
            })
            .collect();
        s.text.extend(table);
        if !pts.is_empty() {
            // Log-linear, as the seed plots it: log10 of the fraction against μ.
            let logs: Vec<(f64, f64)> = pts.iter().filter(|p| p.1 > 0.0).map(|p| (p.0, p.1.log10())).collect();
            series.push(Series::new(kappa_label(k), SeriesKind::LineAndMarkers, logs).with_color(c));
        }
    }
    if series.is_empty() {
        s.text.push("No finished point has in-run collision tracking: regime figures left out.".into());
    } else {
        let fig = Figure {
            title: "fraction of binary collisions in gross sliding against mu".into(),
            x_label: "mu".into(),
            y_label: "log10(gross-sliding fraction)".into(),
            series,
            legend: LegendPosition::UpperRight,
            ..Figure::default()
        };
        draw(fig, &out, "gross_sliding_mu", "gross-sliding fraction against μ per κ (log-linear)", &mut s);
    }
    sections.push(s);
    let c = "fraction of contacts in gross sliding decreases with μ";
    if compared == 0 {
        claims.push(not_measured(c, "figures 5-7 of the seed", "needs two finished μ at one κ with in-run tracking"));
    } else {
        let v = if decreasing == compared { "reproduced" } else { "differs" };
        claims.push(claim(c, "decreases", format!("decreasing for {decreasing} of {compared} κ"), v.into()));
    }

    // Binary-collision sweeps and claims from them.
    let mut s =
        Section::new("Binary-collision sweeps (dem collide sweep), μ = 0.5, e_n = 0.95, sphere target, Δt = t_c/200");
    let mut sweeps: Vec<(f64, Vec<CollideReport>)> = Vec::new();
    if study.file.sweep.enabled {
        for &k in &study.kappas {
            let a = model_args(k, 0.5);
            let sw = &study.file.sweep;
            match crate::collide::sweep(&a, sw.x_min, sw.x_max, sw.points) {
                Ok(rows) => {
                    let csv = out.join(format!("sweep_kappa{}.csv", super::short(k)));
                    atomic_write(&csv, crate::collide::sweep_csv(&rows, false).as_bytes())
                        .map_err(|e| e.to_string())?;
                    match crate::collide::write_sweep_figures(&rows, &a, &csv) {
                        Ok(_) => {
                            let stem = csv.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
                            s.figures.push((format!("{stem}_beta_x.png"), format!("β against X, {}", kappa_label(k))));
                            s.figures
                                .push((format!("{stem}_psi2_psi1.png"), format!("ψ₂ against ψ₁, {}", kappa_label(k))));
                        }
                        Err(e) => s.text.push(format!("sweep figures for {}: {e}", kappa_label(k))),
                    }
                    sweeps.push((k, rows));
                }
                Err(e) => s.text.push(format!("sweep for {}: {e}", kappa_label(k))),
            }
        }
    } else {
        s.text.push("Sweeps disabled in the study file (`sweep.enabled = false`).".into());
    }
    let sweep_section = s;
    sweep_claims(&sweeps, &mut claims);

    // Collisions from the bed.
    let mut s = Section::new("Collisions in the bed (post hoc, from dumps)");
    if window {
        s.text.push("Collision records come from each point's collision window (a last stage at the production time step with dense frames).".into());
    }
    for (c, &k) in study.kappas.iter().enumerate() {
        let mut pts = Vec::new();
        let mut psi = Vec::new();
        for d in data.iter().filter(|d| d.point.model == reference && near(d.point.kappa, k)) {
            let Some(cs) = &d.collisions else { continue };
            let (Some(bi), Some(ji)) = (cs.idx("binary"), cs.idx("j")) else { continue };
            let (Some(x), Some(b), Some(p1), Some(p2)) = (cs.col("x"), cs.col("beta"), cs.col("psi1"), cs.col("psi2"))
            else {
                continue;
            };
            for (r, row) in cs.rows.iter().enumerate() {
                let binary = matches!(row.get(bi).map(String::as_str), Some("true" | "1"));
                if binary && row.get(ji).map(String::as_str) != Some("base") {
                    pts.push((x[r], b[r]));
                    psi.push((p1[r], p2[r]));
                }
            }
        }
        if pts.is_empty() {
            s.text.push(format!("β against X for {}: no binary collision records; left out.", kappa_label(k)));
            continue;
        }
        let stride = pts.len().div_ceil(5000).max(1);
        let pts: Vec<(f64, f64)> = pts.into_iter().step_by(stride).collect();
        let psi: Vec<(f64, f64)> = psi.into_iter().step_by(stride).collect();
        let th = RegimeTheory { kappa: k, e: 0.95 };
        let xs: Vec<f64> = pts.iter().map(|p| p.0).filter(|x| *x > 0.0 && x.is_finite()).collect();
        let (lo, hi) = xs.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let mut series =
            vec![Series::markers(format!("{} ({} collisions)", kappa_label(k), pts.len()), pts.clone()).with_color(c)];
        let mut vlines = vec![(th.x_of_psi1(1.0), "psi1 = 1".to_string())];
        if let Some(g) = th.gross_sliding_boundary() {
            vlines.push((th.x_of_psi1(g), "psi1 = 4 chi - 1".into()));
        }
        if lo.is_finite() && hi > lo {
            series.push(
                Series::dashed("Walton sliding: beta = -1 + X", RegimeTheory::sliding_line(&log_space(lo, hi, 200)))
                    .with_color(7),
            );
        }
        if let Some((_, rows)) = sweeps.iter().find(|s| near(s.0, k)) {
            let line: Vec<(f64, f64)> = rows.iter().map(|r| (r.x, r.beta)).collect();
            series.push(Series::line("binary collision, mu 0.5, dt = t_c/200", line).with_color(3));
        }
        let fig = Figure {
            title: format!("beta against X, bed collisions, {}", kappa_label(k)),
            x_label: "X = 3.5 mu (1 + e_n) v_n / v_s".into(),
            y_label: "beta".into(),
            log_x: true,
            y_range: Some((-1.05, 1.05)),
            series,
            vertical_lines: vlines,
            legend: LegendPosition::LowerRight,
            ..Figure::default()
        };
        let tag = format!("kappa{}", super::short(k));
        draw(
            fig,
            &out,
            &format!("collisions_beta_x_{tag}"),
            &format!("β against X of binary collisions in the bed, {} (all μ)", kappa_label(k)),
            &mut s,
        );
        if near(k, 0.75) {
            let p1: Vec<f64> = psi.iter().map(|p| p.0).filter(|v| v.is_finite() && *v > 0.0).collect();
            let hi = p1.iter().copied().fold(0.0, f64::max);
            let mut series = vec![Series::markers(kappa_label(k), psi).with_color(c)];
            if hi > 0.0 {
                series.push(
                    Series::dashed("gross sliding: psi2 = psi1 - 2 chi (1 + e)", th.gross_sliding_line(&[0.0, hi]))
                        .with_color(7),
                );
            }
            let fig = Figure {
                title: "psi2 against psi1, bed collisions, kappa = 3/4".into(),
                x_label: "psi1".into(),
                y_label: "psi2".into(),
                series,
                legend: LegendPosition::UpperLeft,
                ..Figure::default()
            };
            draw(
                fig,
                &out,
                "collisions_psi2_psi1_kappa0.75",
                "ψ₂ against ψ₁ of binary collisions in the bed, κ = 3/4",
                &mut s,
            );
        }
    }
    // CN distribution.
    if let Some(m) = mu5 {
        let mut series = Vec::new();
        for (c, &k) in study.kappas.iter().enumerate() {
            let Some(cn) = get(k, m).and_then(|d| d.summary.get("cn_distribution")).and_then(Value::as_array) else {
                continue;
            };
            let pts: Vec<(f64, f64)> =
                cn.iter().filter_map(|e| Some((e.get("k")?.as_f64()?, e.get("p")?.as_f64()?))).collect();
            if !pts.is_empty() {
                series.push(Series::new(kappa_label(k), SeriesKind::LineAndMarkers, pts).with_color(c));
            }
        }
        if series.is_empty() {
            s.text.push(format!("CN distribution: no finished point at μ = {m}; left out."));
        } else {
            let fig = Figure {
                title: format!("coordination number distribution, mu = {m}"),
                x_label: "CN".into(),
                y_label: "P(CN = k | CN >= 1)".into(),
                series,
                ..Figure::default()
            };
            draw(fig, &out, "cn_distribution", &format!("P(CN) over particles with CN ≥ 1 at μ = {m}"), &mut s);
        }
    }
    sections.push(s);

    sections.push(sweep_section);
    sections.push(force_history_section(&out)?);

    // Convergence.
    let mut s = Section::new("Time-step convergence (the paper's appendix B), κ = 3/4, μ = 0.5");
    let cv = &study.file.convergence;
    if cv.enabled {
        let a = model_args(0.75, 0.5);
        match crate::collide::convergence(&a, 0.1, 20.0, cv.points, &cv.resolutions) {
            Ok(rows) => {
                let mut changes = crate::collide::convergence_changes(&rows, cv.x_limit);
                changes.extend(crate::collide::convergence_changes(&rows, f64::INFINITY));
                for ch in &changes {
                    s.text.push(format!(
                        "first increment {}: t_c/{} → t_c/{}: max |Δβ| = {:.4} at X = {:.3} (X ≤ {})",
                        ch.first_increment, ch.coarse, ch.fine, ch.max_beta_change, ch.at_x, ch.x_limit
                    ));
                }
                let json = serde_json::to_string_pretty(&changes).map_err(|e| e.to_string())?;
                atomic_write(&out.join("convergence.json"), json.as_bytes()).map_err(|e| e.to_string())?;
                atomic_write(&out.join("convergence.csv"), crate::collide::convergence_csv(&rows).as_bytes())
                    .map_err(|e| e.to_string())?;
                match crate::collide::write_convergence_figures(&rows, &a, &out) {
                    Ok(_) => {
                        s.figures.push(("convergence_full.png".into(), "full first increment".into()));
                        s.figures.push((
                            "convergence_overlap_weighted.png".into(),
                            "overlap-weighted first increment".into(),
                        ));
                    }
                    Err(e) => s.text.push(format!("convergence figures: {e}")),
                }
            }
            Err(e) => s.text.push(format!("convergence: {e}")),
        }
    } else {
        s.text.push("Convergence disabled in the study file.".into());
    }
    sections.push(s);

    sections.extend(compare::sections(study, &data, dir, &out)?);
    let md = markdown(study, &status_rows, &sections, &claims);
    atomic_write(&out.join("report.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    let html = html(study, &status_rows, &sections, &claims);
    let index = out.join("index.html");
    atomic_write(&index, html.as_bytes()).map_err(|e| e.to_string())?;
    if !quiet {
        eprintln!("report: {} finished point(s) of {}", data.len(), study.points.len());
    }
    Ok(index)
}

/// Claims checked on the binary sweeps.
fn sweep_claims(sweeps: &[(f64, Vec<CollideReport>)], claims: &mut Vec<Claim>) {
    let find = |k: f64| sweeps.iter().find(|s| near(s.0, k)).map(|s| &s.1);
    let x1 = RegimeTheory { kappa: 0.75, e: 0.95 }.x_of_psi1(1.0);
    claims.push(claim(
        "ψ₁ = 1 ↔ X = 5.1 (κ = 3/4, e = 0.95)",
        "5.1",
        format!("{x1:.3} (X ψ₁ = 2χ(1 + e), χ = 7κ/4)"),
        verdict(x1, f64::NAN, 5.1, 0.05),
    ));
    // The appendix's wall example: v = (-100, 0, -50), kappa 2/7, mu 0.5.
    let wall = |en: f64| -> Option<CollideReport> {
        let mut a = model_args(TWO_SEVENTHS, 0.5);
        a.target = crate::collide::TargetChoice::Wall;
        a.en = Some(en);
        let v = dem_core::Vec3::new(-100.0, 0.0, -50.0);
        crate::collide::collide_once(&a, crate::collide::Impact::Velocity(v, dem_core::Vec3::zeros())).ok().map(|r| r.0)
    };
    let c = "wall example β = 0.72 (κ = 2/7, μ = 0.5, v = −100 x̂ − 50 ẑ)";
    match (wall(0.95), wall(0.9644)) {
        (Some(a), Some(b)) => claims.push(claim(
            c,
            "0.72",
            format!(
                "{:.4} with e_w = 0.95; {:.4} with e_w = 0.9644 (|v_t*| = {:.2}, |R ω*| = {:.2})",
                a.beta, b.beta, b.v_t_post, b.spin_post
            ),
            format!(
                "e_w = 0.95: {}; e_w = 0.9644 (docs/physics.md §8: what the paper's numbers imply): {}",
                verdict(a.beta, f64::NAN, 0.72, 0.05),
                verdict(b.beta, f64::NAN, 0.72, 0.05)
            ),
        )),
        _ => claims.push(not_measured(c, "0.72", "the wall collision could not be computed")),
    }
    let boundary = |rows: &[CollideReport]| -> Option<f64> {
        let mut v: Vec<&CollideReport> = rows.iter().collect();
        v.sort_by(|a, b| a.psi1.total_cmp(&b.psi1));
        v.windows(2)
            .find(|w| w[0].regime.to_string() == "near-normal" && w[1].regime.to_string() == "intermediate")
            .map(|w| 0.5 * (w[0].psi1 + w[1].psi1))
    };
    let c = "near-normal → intermediate transition ψ₁ → 1 as κ increases";
    let list: Vec<(f64, f64)> = sweeps.iter().filter_map(|(k, rows)| Some((*k, boundary(rows)?))).collect();
    if list.len() >= 2 {
        let t = list.iter().map(|(k, p)| format!("κ {}: {p:.3}", super::short(*k))).collect::<Vec<_>>().join(", ");
        let closer = list.windows(2).all(|w| (w[1].1 - 1.0).abs() <= (w[0].1 - 1.0).abs() + 1e-9);
        let v = if closer {
            "reproduced (each step in κ brings it closer to 1)"
        } else {
            "differs (not monotone towards 1)"
        };
        claims.push(claim(c, "ψ₁ → 1", t, v.into()));
    } else {
        claims.push(not_measured(c, "ψ₁ → 1", "needs sweeps at two κ with an intermediate regime"));
    }
    // beta > 0 in sliding for v_n/v_s > 0.29 (kappa 2/7: pure sliding below X = 1 + e).
    let c = "β > 0 in sliding for v_n/v_s > 0.29 (κ = 2/7, μ = 0.5, e = 0.95)";
    match find(TWO_SEVENTHS).and_then(|rows| crossing(rows, |r| r.x, true)) {
        Some(x) => {
            let v = x / (3.5 * 0.5 * 1.95);
            claims.push(claim(c, "0.29", format!("{v:.4} (β = 0 at X = {x:.4})"), verdict(v, f64::NAN, 0.293, 0.05)));
        }
        None => claims.push(not_measured(c, "0.29", "needs the κ = 2/7 sweep with a sign change of β")),
    }
    let c = "κ = 2/7 has only two regimes";
    match find(TWO_SEVENTHS) {
        Some(rows) => {
            let mut regs: Vec<String> = Vec::new();
            for r in rows {
                let n = r.regime.to_string();
                if !regs.contains(&n) {
                    regs.push(n);
                }
            }
            let v = if regs.len() == 2 { "reproduced" } else { "differs" };
            claims.push(claim(c, "2", format!("{}: {}", regs.len(), regs.join(", ")), v.into()));
        }
        None => claims.push(not_measured(c, "2", "needs the κ = 2/7 sweep")),
    }
    let c = "near-normal → intermediate transition at ψ₁ = 0.718 (κ = 3/4, force criterion)";
    match find(0.75).and_then(|rows| {
        let mut v: Vec<&CollideReport> = rows.iter().collect();
        v.sort_by(|a, b| a.psi1.total_cmp(&b.psi1));
        v.windows(2)
            .find(|w| w[0].regime.to_string() == "near-normal" && w[1].regime.to_string() == "intermediate")
            .map(|w| 0.5 * (w[0].psi1 + w[1].psi1))
    }) {
        Some(p) => claims.push(claim(
            c,
            "0.718",
            format!("{p:.3} (sweep classifier, sphere target, e_n = 0.95, Δt = t_c/200)"),
            format!(
                "{}; docs/physics.md §8: not derivable, theory gives 1 undamped",
                verdict(p, f64::NAN, 0.718, 0.05)
            ),
        )),
        None => claims.push(not_measured(c, "0.718", "needs the κ = 3/4 sweep crossing both regimes")),
    }
    let c = "β becomes negative near ψ₁ ≈ 0.75 (κ = 3/4)";
    match find(0.75).and_then(|rows| {
        crossing(rows, |r| r.x, false).map(|x| RegimeTheory { kappa: 0.75, e: 0.95 }.x_of_psi1(1.0) / x)
    }) {
        Some(p) => claims.push(claim(c, "0.75", format!("{p:.3}"), verdict(p, f64::NAN, 0.75, 0.05))),
        None => claims.push(not_measured(c, "0.75", "needs the κ = 3/4 sweep with a sign change of β at large X")),
    }
    let c = "data collapse of β(X) for X ≤ 1.3 (κ ≥ 3/4)";
    let hi: Vec<&(f64, Vec<CollideReport>)> = sweeps.iter().filter(|s| s.0 >= 0.75 - 1e-9).collect();
    if hi.len() >= 2 {
        let mut worst = 0.0f64;
        for a in &hi[1..] {
            for (r0, r1) in hi[0].1.iter().zip(&a.1) {
                if r0.x <= 1.3 {
                    worst = worst.max((r0.beta - r1.beta).abs());
                }
            }
        }
        let v = if worst < 0.02 { "reproduced" } else { "differs" };
        claims.push(claim(
            c,
            "collapse",
            format!("max |Δβ| between κ ≥ 3/4 for X ≤ 1.3: {worst:.4}"),
            format!("{v} (criterion |Δβ| < 0.02)"),
        ));
    } else {
        claims.push(not_measured(c, "collapse", "needs sweeps at two κ ≥ 3/4"));
    }
}

/// X where β changes sign: the first crossing from below (`rising`) scanning up in X, or the
/// last crossing from above scanning up (`!rising`), interpolated linearly in log X.
fn crossing(rows: &[CollideReport], x: impl Fn(&CollideReport) -> f64, rising: bool) -> Option<f64> {
    let mut v: Vec<&CollideReport> = rows.iter().collect();
    v.sort_by(|a, b| x(a).total_cmp(&x(b)));
    let mut found = None;
    for w in v.windows(2) {
        let (a, b) = (w[0], w[1]);
        let hit = if rising { a.beta < 0.0 && b.beta >= 0.0 } else { a.beta > 0.0 && b.beta <= 0.0 };
        if hit {
            let (la, lb) = (x(a).ln(), x(b).ln());
            let t = a.beta / (a.beta - b.beta);
            found = Some((la + t * (lb - la)).exp());
            if rising {
                break;
            }
        }
    }
    found
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn intro(study: &Study) -> Vec<String> {
    let first = study.points.first();
    let stages = first
        .map(|p| {
            p.scenario
                .stages
                .iter()
                .map(|s| {
                    let len = s
                        .steps
                        .map(|n| format!("{n} steps"))
                        .or(s.cycles.map(|c| format!("{c} cycles")))
                        .unwrap_or_default();
                    format!("{} ({len} at t_c/{}, dump every {})", s.name, s.dt_over_tc, s.dump_every.unwrap_or(0))
                })
                .collect::<Vec<_>>()
                .join(", ")
        })
        .unwrap_or_default();
    vec![
        format!(
            "Study `{}`: {}κ ∈ {{{}}} × μ ∈ {{{}}}, {} points, {} particles per point.",
            study.file.name,
            if study.models.len() > 1 {
                format!(
                    "models {} (the figures and claims below are {}'s; the others are compared with it at the end) × ",
                    study.models.join(", "),
                    study.models[0]
                )
            } else {
                String::new()
            },
            study.kappas.iter().map(|&k| super::short(k)).collect::<Vec<_>>().join(", "),
            study.mus.iter().map(|&m| super::short(m)).collect::<Vec<_>>().join(", "),
            study.points.len(),
            first.map(|p| p.scenario.particles.count).unwrap_or(0)
        ),
        format!("Stages of every point: {stages}."),
        match first.map(|p| (p.scenario.particles.count, p.scenario.domain.lx, p.scenario.domain.ly)) {
            Some((6400, lx, ly)) if lx == 40.0 && ly == 40.0 => {
                "Each point is the paper's bed (6400 spheres, 40 d x 40 d).".into()
            }
            Some((n, lx, ly)) => format!(
                "Each point is {n} spheres in {lx} d x {ly} d, not the paper's bed (6400 spheres, 40 d x 40 d): \
                 the numbers below are indicative, not a reproduction."
            ),
            None => String::new(),
        },
        "A first stage with `until_steady` runs past its minimum until its kinetic energy is steady (the `paper` \
         preset: at least 1e6 steps); `dem analyze` also detects the steady state on energy.csv and uses only the \
         frames after it."
            .into(),
        "Errors are block standard errors from `dem analyze`. A claim counts as reproduced when our value lies \
         within 10 % of the paper's (5 % for single-collision numbers, 25 % for the near-base temperature), or \
         within 2σ when 2σ is under half the paper's value; within a larger 2σ it is inconclusive."
            .into(),
    ]
}

fn markdown(
    study: &Study,
    status: &[(String, f64, f64, String, String)],
    sections: &[Section],
    claims: &[Claim],
) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "# κ study report: {}\n", study.file.name);
    for t in intro(study) {
        let _ = writeln!(m, "{t}\n");
    }
    let _ = writeln!(m, "## The paper's quantitative claims\n");
    let _ = writeln!(m, "| claim | paper | ours | verdict |\n|---|---|---|---|");
    for c in claims {
        let _ = writeln!(m, "| {} | {} | {} | {} |", c.claim, c.paper, c.ours, c.verdict);
    }
    let _ = writeln!(m, "\n## Points\n\n| point | κ | μ | status | error |\n|---|---|---|---|---|");
    for (n, k, mu, s, e) in status {
        let _ = writeln!(m, "| {n} | {k:.4} | {mu} | {s} | {} |", e.replace('|', "/").replace('\n', " "));
    }
    for s in sections {
        let _ = writeln!(m, "\n## {}\n", s.title);
        for t in &s.text {
            let _ = writeln!(m, "{t}\n");
        }
        for (f, c) in &s.figures {
            let _ = writeln!(m, "![{c}]({f})\n");
        }
    }
    m
}

/// A paragraph of a section as HTML: a markdown table (lines `| a | b |`, the second the
/// separator) as a table, anything else as a paragraph.
fn html_block(t: &str) -> String {
    if !t.starts_with("| ") {
        return format!("<p>{}</p>", esc(t));
    }
    let cells = |line: &str| -> Vec<String> {
        line.trim().trim_start_matches('|').trim_end_matches('|').split('|').map(|c| esc(c.trim())).collect()
    };
    let mut out = String::from("<table>");
    for (k, line) in t.lines().filter(|l| !l.trim().is_empty()).enumerate() {
        match k {
            0 => {
                let _ =
                    write!(out, "<tr>{}</tr>", cells(line).iter().map(|c| format!("<th>{c}</th>")).collect::<String>());
            }
            1 => {} // the separator
            _ => {
                let _ =
                    write!(out, "<tr>{}</tr>", cells(line).iter().map(|c| format!("<td>{c}</td>")).collect::<String>());
            }
        }
    }
    out.push_str("</table>");
    out
}

fn html(
    study: &Study,
    status: &[(String, f64, f64, String, String)],
    sections: &[Section],
    claims: &[Claim],
) -> String {
    let mut h = String::new();
    let _ = writeln!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>κ study {}</title>\n<style>\
         body{{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}}\
         table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}}\
         figure{{display:inline-block;margin:0.5em}}img{{max-width:520px}}</style></head><body>",
        esc(&study.file.name)
    );
    let _ = writeln!(h, "<h1>κ study report: {}</h1>", esc(&study.file.name));
    for t in intro(study) {
        let _ = writeln!(h, "<p>{}</p>", esc(&t));
    }
    let _ = writeln!(
        h,
        "<h2>The paper's quantitative claims</h2>\n<table><tr><th>claim</th><th>paper</th><th>ours</th><th>verdict</th></tr>"
    );
    for c in claims {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(&c.claim),
            esc(&c.paper),
            esc(&c.ours),
            esc(&c.verdict)
        );
    }
    let _ = writeln!(
        h,
        "</table>\n<h2>Points</h2>\n<table><tr><th>point</th><th>κ</th><th>μ</th><th>status</th><th>error</th></tr>"
    );
    for (n, k, mu, s, e) in status {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{k:.4}</td><td>{mu}</td><td>{}</td><td>{}</td></tr>",
            esc(n),
            esc(s),
            esc(e)
        );
    }
    let _ = writeln!(h, "</table>");
    for s in sections {
        let _ = writeln!(h, "<h2>{}</h2>", esc(&s.title));
        for t in &s.text {
            let _ = writeln!(h, "{}", html_block(t));
        }
        for (f, c) in &s.figures {
            let _ = writeln!(
                h,
                "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
                esc(f),
                esc(c),
                esc(c)
            );
        }
    }
    let _ = writeln!(h, "</body></html>");
    h
}

#[cfg(test)]
mod tests {
    use super::{Csv, convention_claims, differences};

    /// Both readings of the paper's % difference, against a computation here: KE_R 1.95 at
    /// κ = 2/7 and 1.0 at 3/4 is +95 % relative to 3/4 and +48.7 % relative to 2/7.
    #[test]
    fn the_two_conventions_of_the_percent_difference() {
        let [two, three] = differences((1.95, 0.0), (1.0, 0.02));
        assert!((three.0 - 95.0).abs() < 1e-12 && (two.0 - 100.0 * 0.95 / 1.95).abs() < 1e-12);
        // d/db of 100 (a − b)/b is −100 a/b²; of 100 (a − b)/a it is −100/a.
        assert!((three.1 - 100.0 * 1.95 * 0.02).abs() < 1e-12);
        assert!((two.1 - 100.0 * 0.02 / 1.95).abs() < 1e-12);
    }

    /// The convention is adopted only when both claims fit it within 2σ: KE_T 30.1 ± 1.2 % and
    /// KE_R 48.7 ± 2.7 % relative to 2/7 fit the paper's 30 % and 52 %; relative to 3/4 they are
    /// 43 ± 2.5 % and 95 ± 10 %, which do not. With larger differences neither fits, and both
    /// are shown.
    #[test]
    fn a_convention_is_adopted_only_when_both_claims_fit_it() {
        let t = differences((1.43, 0.02), (1.0, 0.01));
        let r = differences((1.95, 0.1), (1.0, 0.01));
        let claims = convention_claims(t, r);
        assert_eq!(claims.len(), 2);
        for c in &claims {
            assert!(c.verdict.starts_with("consistent with the reading relative to κ = 2/7"), "{}", c.verdict);
            assert!(c.verdict.contains("relative to κ = 3/4: differs"), "the other reading judged too: {}", c.verdict);
            assert!(c.ours.contains("relative to κ = 3/4"), "both are shown: {}", c.ours);
        }
        assert!(claims[1].verdict.contains("reproduced"), "{}", claims[1].verdict);
        let t = differences((2.0, 0.001), (1.0, 0.001));
        let r = differences((3.0, 0.001), (1.0, 0.001));
        for c in convention_claims(t, r) {
            assert!(c.verdict.starts_with("no convention fits both claims"), "{}", c.verdict);
            assert!(c.verdict.contains("differs"), "{}", c.verdict);
        }
    }
    use std::path::PathBuf;

    /// `text` written as `name` in a scratch folder of this test process.
    fn file(name: &str, text: &[u8]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dem-report-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    /// Columns by the header's names; empty lines left out; a field that is missing, quoted or
    /// not a number is NaN.
    #[test]
    fn columns_by_name_with_nan_where_there_is_no_number() {
        let csv =
            Csv::read(&file("good.csv", b"h,phi\r\n0.5,0.25\r\n\r\n1.5\n\n2.5,\"0.5\"\n3.5,x\n4.5,0.125")).unwrap();
        assert_eq!(csv.header, ["h", "phi"]);
        assert_eq!(csv.col("h").unwrap(), [0.5, 1.5, 2.5, 3.5, 4.5]);
        let phi = csv.col("phi").unwrap();
        assert_eq!((phi[0], phi[4]), (0.25, 0.125));
        assert!(phi[1..4].iter().all(|v| v.is_nan()), "{phi:?}");
        assert!(csv.col("n").is_none());
        assert_eq!(csv.rows[2], ["2.5", "\"0.5\""]);
    }

    /// An empty file is none (the caller falls back to another); an empty line 1 is a header
    /// without names; a file that is not text, or has a line past the limit, is none.
    #[test]
    fn empty_binary_and_endless_files() {
        assert!(Csv::read(&file("empty.csv", b"")).is_none());
        let blank = Csv::read(&file("blank.csv", b"\nh\n1\n")).unwrap();
        assert_eq!(blank.header, [""]);
        assert!(blank.col("h").is_none());
        assert!(Csv::read(&file("binary.csv", b"h\n1\n\xff\n")).is_none());
        let long = format!("h\n1\n{}\n", "2".repeat(dem_analysis::dump::MAX_LINE_BYTES));
        assert!(Csv::read(&file("long.csv", long.as_bytes())).is_none());
        assert!(Csv::read(std::path::Path::new("/nonexistent/dem/report.csv")).is_none());
    }
}
