//! The model comparison of a study run with several contact models (`models = [...]`): for
//! each model against the reference (the first), the bed's numbers at every point (κ, μ) side
//! by side with a verdict decided by a rule fixed before the runs ([`verdict`]), the height
//! above which their temperature profiles agree, the collisions the beds produced (β against X,
//! e_n) and the fraction of TC collisions; written into the report and as
//! `report/model_comparison.csv`, one row per (model pair, point, quantity). Per height bin
//! ([`HEIGHT_BIN`] wide, from the base's mean height `base.height`), the particle–particle
//! collisions of each bed with their fraction of TC collisions (event-driven runs) and of
//! non-binary contacts (soft runs), from the `z` column of `collisions.csv`; written into the
//! report and as `report/compare-collisions-by-height.csv` ([`BY_HEIGHT_HEADER`]).
//!
//! The numbers come from each point's own outputs only: `analysis/summary.json` (block
//! standard errors of `dem analyze`), `analysis/profiles.csv`, the run's `energy.csv` and
//! `collisions.csv` and `summary.json`.

use super::{Csv, Data, Section, draw, kappa_label, near};
use crate::output::atomic_write;
use dem_analysis::plot::{Figure, LegendPosition, Series, SeriesKind};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// A value and its standard error.
type Measured = (f64, f64);

/// Differences within this many combined standard errors agree.
pub const AGREE_SIGMAS: f64 = 3.0;

/// The header of `model_comparison.csv`.
pub const COMPARISON_HEADER: &str =
    "reference,model,kappa,mu,quantity,reference_value,reference_err,value,value_err,difference,sigmas,percent,verdict";

/// A comparison of a model's value `b ± eb` with the reference's `a ± ea`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// `b − a`.
    pub difference: f64,
    /// `|b − a|` over the combined standard error `√(ea² + eb²)` (0 for equal values, ∞ for
    /// different ones with both errors 0).
    pub sigmas: f64,
    /// `100 (b − a)/|a|`.
    pub percent: f64,
    /// Whether the difference is within [`AGREE_SIGMAS`] combined standard errors.
    pub agrees: bool,
}

/// The rule, stated in the report before any number: `b` agrees with `a` when
/// `|b − a| ≤ 3 √(ea² + eb²)`; otherwise the difference is given in combined standard errors
/// and in percent of `a`. Without a finite error on both sides nothing is decided (`None`).
pub fn verdict(a: (f64, f64), b: (f64, f64)) -> Option<Comparison> {
    let ((a, ea), (b, eb)) = (a, b);
    if !(a.is_finite() && b.is_finite() && ea.is_finite() && eb.is_finite()) {
        return None;
    }
    let combined = (ea * ea + eb * eb).sqrt();
    let difference = b - a;
    let sigmas = if combined > 0.0 {
        difference.abs() / combined
    } else if difference == 0.0 {
        0.0
    } else {
        f64::INFINITY
    };
    let percent = if a != 0.0 { 100.0 * difference / a.abs() } else { f64::NAN };
    Some(Comparison { difference, sigmas, percent, agrees: difference.abs() <= AGREE_SIGMAS * combined })
}

/// The verdict's words.
pub fn verdict_text(c: Option<Comparison>) -> String {
    match c {
        None => "undecided (no standard error)".into(),
        Some(c) if c.agrees => format!("agrees ({:.1} σ)", c.sigmas),
        Some(c) => format!("differs by {:.1} σ ({:+.1} %)", c.sigmas, c.percent),
    }
}

/// The mean of `values` and its standard error from `blocks` consecutive blocks of equal
/// length (the rest left out); NaN error with fewer than two blocks.
pub fn block_mean(values: &[f64], blocks: usize) -> (f64, f64) {
    let blocks = blocks.min(values.len() / 2);
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean_all = values.iter().sum::<f64>() / values.len() as f64;
    if blocks < 2 {
        return (mean_all, f64::NAN);
    }
    let size = values.len() / blocks;
    let means: Vec<f64> = values.chunks_exact(size).take(blocks).map(|c| c.iter().sum::<f64>() / size as f64).collect();
    let m = means.iter().sum::<f64>() / blocks as f64;
    let var = means.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (blocks - 1) as f64;
    (m, (var / blocks as f64).sqrt())
}

/// Blocks of the z_cm mean.
const Z_BLOCKS: usize = 10;

/// The quantities compared, by the name in `model_comparison.csv`.
pub const QUANTITIES: [&str; 6] = ["ke_t", "ke_r", "z_cm", "s_z_over_s_x", "skew_vz_std", "t_near_base"];

/// A point's value and error of `quantity` (one of [`QUANTITIES`]).
fn quantity(d: &Data, run: &Path, stage: Option<&str>, quantity: &str) -> Option<(f64, f64)> {
    match quantity {
        "ke_t" | "ke_r" | "skew_vz_std" => d.val(quantity),
        "s_z_over_s_x" => {
            // Errors propagated as if independent (they come from the same frames: an
            // overestimate when they are positively correlated).
            let (x, ex) = d.val("s_x")?;
            let (z, ez) = d.val("s_z")?;
            let r = z / x;
            Some((r, r.abs() * ((ex / x).powi(2) + (ez / z).powi(2)).sqrt()))
        }
        // Compared at one height for both models: `near_base_pair`.
        "t_near_base" => None,
        "z_cm" => {
            // The production stage's rows from the steady state on (`dem analyze`'s onset, a
            // step of the run's numbering, which event-driven runs share).
            let energy = Csv::read(&run.join("energy.csv"))?;
            let (zi, si, ti) = (energy.idx("z_cm")?, energy.idx("stage")?, energy.idx("step")?);
            let onset = d.summary.get("steady_state_step").and_then(Value::as_u64).unwrap_or(0);
            let values: Vec<f64> = energy
                .rows
                .iter()
                .filter(|r| stage.is_none_or(|s| r.get(si).map(String::as_str) == Some(s)))
                .filter(|r| r.get(ti).and_then(|v| v.parse::<u64>().ok()).is_some_and(|step| step >= onset))
                .filter_map(|r| r.get(zi)?.parse().ok())
                .collect();
            (!values.is_empty()).then(|| block_mean(&values, Z_BLOCKS))
        }
        _ => None,
    }
}

/// The temperature of the lowest profile bin where both profiles have one (matched by its
/// height `h`), for each: the near-base temperature compared at one height.
fn near_base_pair(a: &Data, b: &Data) -> Option<((f64, f64), (f64, f64))> {
    let bins = |d: &Data| -> Option<Vec<(f64, f64, f64)>> {
        let p = d.profiles.as_ref()?;
        let (h, t, e) = (p.col("h")?, p.col("T")?, p.col("T_err")?);
        Some(h.iter().zip(&t).zip(&e).map(|((&h, &t), &e)| (h, t, e)).filter(|q| q.1.is_finite()).collect())
    };
    let (a, b) = (bins(a)?, bins(b)?);
    a.iter().find_map(|&(h, t, e)| {
        let &(_, tb, eb) = b.iter().find(|q| (q.0 - h).abs() < 1e-9)?;
        Some(((t, e), (tb, eb)))
    })
}

/// The lowest height from which on the two temperature profiles agree bin by bin (same `h`,
/// both finite with errors) up to `top` (the reference's `ke_height`: above it the bins are
/// too dilute for their errors to mean much), if they do there; `None` if the first has no
/// bin below `top`.
fn agreement_height(a: &Csv, b: &Csv, top: f64) -> Option<Result<f64, ()>> {
    let bins = |p: &Csv| -> Option<Vec<(f64, f64, f64)>> {
        let (h, t, e) = (p.col("h")?, p.col("T")?, p.col("T_err")?);
        Some(h.iter().zip(&t).zip(&e).map(|((&h, &t), &e)| (h, t, e)).collect())
    };
    let (a, b) = (bins(a)?, bins(b)?);
    // The first profile's bins with a temperature and an error (the empty top of the bed has
    // none); one the second lacks, or without a verdict, counts as not agreeing, so that
    // agreement is never carried across a gap.
    let a: Vec<(f64, f64, f64)> = a.into_iter().filter(|q| q.0 <= top && q.1.is_finite() && q.2.is_finite()).collect();
    let shared: Vec<(f64, bool)> = a
        .iter()
        .map(|&(h, t, e)| {
            let agrees = b
                .iter()
                .find(|q| (q.0 - h).abs() < 1e-9)
                .and_then(|&(_, tb, eb)| verdict((t, e), (tb, eb)))
                .is_some_and(|c| c.agrees);
            (h, agrees)
        })
        .collect();
    if shared.is_empty() {
        return None;
    }
    // From the top down, the bins that agree without a break.
    let mut height = Err(());
    for &(h, agrees) in shared.iter().rev() {
        if !agrees {
            break;
        }
        height = Ok(h);
    }
    Some(height)
}

/// `quantity` of the reference's point `a` and the model's point `b` (run directories `ra`,
/// `rb`): each its own, the near-base temperature at a height both have.
fn values(a: &Data, b: &Data, ra: &Path, rb: &Path, q: &str) -> (Option<Measured>, Option<Measured>) {
    if q == "t_near_base" {
        return near_base_pair(a, b).map_or((None, None), |(x, y)| (Some(x), Some(y)));
    }
    (quantity(a, ra, production_stage(a).as_deref(), q), quantity(b, rb, production_stage(b).as_deref(), q))
}

/// The stage whose energy rows the z_cm mean is taken over: the last before the collision
/// window (the production stage).
fn production_stage(d: &Data) -> Option<String> {
    let stages = &d.point.scenario.stages;
    stages.iter().rev().find(|s| s.name != crate::study::COLLISION_STAGE).map(|s| s.name.clone())
}

/// Width of the height bins of the collisions-by-height table (length): 2 d, the runs' unit
/// of length being the particle diameter d.
pub const HEIGHT_BIN: f64 = 2.0;

/// The most bins the collisions-by-height table lists from its lowest to its highest
/// collision; a wider spread (a stray particle far above the bed) lists the non-empty bins only.
const MAX_HEIGHT_BINS: i64 = 500;

/// The header of `compare-collisions-by-height.csv`: one row per (model pair, point, bed,
/// height bin). `run` is the bed's model (the pair's `reference` or `model`); `h_low`, `h_high`
/// the bin's edges above the base's mean height (length, d); `n` its particle–particle
/// collisions; `non_binary` (soft runs) and `tc` (event-driven runs) the fractions of them
/// not binary and made elastic by the TC model, each with its binomial standard error
/// `sqrt(p(1-p)/n)`; `NaN` where the fraction does not apply to the bed's engine or `n = 0`.
pub const BY_HEIGHT_HEADER: &str = "reference,model,kappa,mu,run,h_low,h_high,n,non_binary,non_binary_err,tc,tc_err";

/// The particle–particle collisions of one height bin.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HeightCounts {
    /// Collisions whose contact point lies in the bin.
    pub n: usize,
    /// Of them, those not binary (`binary` neither `true` nor `1`).
    pub non_binary: usize,
    /// Of them, those made elastic and smooth by the TC model (`tc` true, or regime `tc`).
    pub tc: usize,
}

/// The particle–particle collisions of a `collisions.csv` by the height of their contact point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ByHeight {
    /// Counts by bin index `k` (bin `k`: `base + k w ≤ z < base + (k + 1) w`, `k` < 0 below the
    /// base's mean height); only bins with a collision.
    pub bins: BTreeMap<i64, HeightCounts>,
    /// Whether the file is an event-driven run's (it has a `tc` column): TC fractions apply,
    /// and every collision is binary; a soft run's has non-binary contacts and no TC model.
    pub event_driven: bool,
    /// Particle–particle rows left out for a `z` that is not a finite number.
    pub without_height: usize,
}

/// `collisions` (a `collisions.csv`) binned by `z`, the height of the contact point, in bins
/// of width `width` from `base` (lengths): particle–particle rows only (`j` a particle id, not
/// a wall's name). `Err` with the reason for a file without the columns (`z`, `j`, `binary`;
/// files from before this dem have no `z`).
fn collisions_by_height(collisions: &Csv, base: f64, width: f64) -> Result<ByHeight, String> {
    let Some(zi) = collisions.idx("z") else {
        return Err("no height column: rerun with this dem".into());
    };
    let (Some(ji), Some(bi)) = (collisions.idx("j"), collisions.idx("binary")) else {
        return Err("no `j` or `binary` column".into());
    };
    let (ti, ri) = (collisions.idx("tc"), collisions.idx("regime"));
    let mut out = ByHeight { event_driven: ti.is_some(), ..ByHeight::default() };
    let flag = |r: &[String], k: Option<usize>| k.and_then(|k| r.get(k)).is_some_and(|v| v == "true" || v == "1");
    for r in &collisions.rows {
        if r.get(ji).is_none_or(|j| j.parse::<u64>().is_err()) {
            continue;
        }
        let Some(z) = r.get(zi).and_then(|v| v.parse::<f64>().ok()).filter(|z| z.is_finite()) else {
            out.without_height += 1;
            continue;
        };
        let k = ((z - base) / width).floor();
        // A height beyond i64 (only a broken file has one) is left out with the unreadable ones.
        if !k.is_finite() || k.abs() >= 1e15 {
            out.without_height += 1;
            continue;
        }
        let c = out.bins.entry(k as i64).or_default();
        c.n += 1;
        c.non_binary += !flag(r, Some(bi)) as usize;
        c.tc += (flag(r, ti) || ri.and_then(|k| r.get(k)).is_some_and(|v| v == "tc")) as usize;
    }
    Ok(out)
}

/// The fraction `k/n` and its binomial standard error `sqrt(p(1-p)/n)`; `None` for `n = 0`.
pub fn binomial(k: usize, n: usize) -> Option<Measured> {
    (n > 0).then(|| {
        let p = k as f64 / n as f64;
        (p, (p * (1.0 - p) / n as f64).sqrt())
    })
}

/// The collisions-by-height paragraph and table (Markdown, the table a paragraph of its own)
/// of the point (κ, μ) for the reference's bed and the model's (`names`, `beds`), its rows
/// appended to `csv` ([`BY_HEIGHT_HEADER`]).
fn height_table(names: (&str, &str), kappa: f64, mu: f64, beds: (&Data, &Data), csv: &mut String) -> Vec<String> {
    let (reference, model) = names;
    let mut text = format!(
        "Collisions by height, {}, μ = {mu}: the particle–particle collisions of each bed's `collisions.csv` \
         in bins of {HEIGHT_BIN} d of the contact point's height z above the base's mean height \
         (`base.height`); the fraction of TC collisions (event-driven beds) and of non-binary contacts \
         (soft beds), each ± its binomial standard error √(p(1−p)/n); also in \
         `compare-collisions-by-height.csv` (columns `{BY_HEIGHT_HEADER}`).",
        kappa_label(kappa)
    );
    let mut binned = Vec::new();
    for (d, name) in [(beds.0, reference), (beds.1, model)] {
        let base = d.point.scenario.base.height;
        match d.collisions.as_ref().map(|c| collisions_by_height(c, base, HEIGHT_BIN)) {
            None => {
                let _ = write!(text, " {name}: no collision records.");
            }
            Some(Err(why)) => {
                let _ = write!(text, " {name}: {why}.");
            }
            Some(Ok(h)) => {
                if h.without_height > 0 {
                    let _ =
                        write!(text, " {name}: {} particle collisions without a height left out.", h.without_height);
                }
                binned.push((name, h));
            }
        }
    }
    let keys: Vec<i64> = {
        let all: std::collections::BTreeSet<i64> = binned.iter().flat_map(|(_, h)| h.bins.keys().copied()).collect();
        match (all.first(), all.last()) {
            (Some(&lo), Some(&hi)) if hi - lo < MAX_HEIGHT_BINS => (lo..=hi).collect(),
            _ => all.into_iter().collect(),
        }
    };
    if keys.is_empty() {
        if !binned.is_empty() {
            text.push_str(" No particle–particle collisions with a height.");
        }
        return vec![text];
    }
    let mut table = String::from("| h (d) | bed | n | non-binary | TC |\n|---|---|---|---|---|\n");
    let cell = |f: Option<Measured>| f.map_or("—".to_string(), |(p, e)| format!("{p:.4} ± {e:.4}"));
    let nan = |f: Option<Measured>| f.unwrap_or((f64::NAN, f64::NAN));
    for &k in &keys {
        let (lo, hi) = (k as f64 * HEIGHT_BIN, (k + 1) as f64 * HEIGHT_BIN);
        for (name, h) in &binned {
            let c = h.bins.get(&k).copied().unwrap_or_default();
            let non_binary = binomial(c.non_binary, c.n).filter(|_| !h.event_driven);
            let tc = binomial(c.tc, c.n).filter(|_| h.event_driven);
            let _ = writeln!(table, "| [{lo}, {hi}) | {name} | {} | {} | {} |", c.n, cell(non_binary), cell(tc));
            let ((nb, nb_err), (t, t_err)) = (nan(non_binary), nan(tc));
            let _ =
                writeln!(csv, "{reference},{model},{kappa},{mu},{name},{lo},{hi},{},{nb},{nb_err},{t},{t_err}", c.n);
        }
    }
    vec![text, table]
}

/// The model comparison sections (one per model against the reference) and the rows of
/// `model_comparison.csv`, written into `out`.
pub(super) fn sections(
    study: &crate::study::Study,
    data: &[Data],
    dir: &Path,
    out: &Path,
) -> Result<Vec<Section>, String> {
    let Some(reference) = study.models.first() else { return Ok(Vec::new()) };
    if study.models.len() < 2 {
        return Ok(Vec::new());
    }
    let run_dir = |d: &Data| crate::study::point_paths(dir, &d.point.name).run;
    let get = |model: &str, kappa: f64, mu: f64| {
        data.iter().find(|d| d.point.model == model && near(d.point.kappa, kappa) && near(d.point.mu, mu))
    };
    let mut csv = format!("{COMPARISON_HEADER}\n");
    let mut by_height = format!("{BY_HEIGHT_HEADER}\n");
    let mut sections = Vec::new();
    for model in &study.models[1..] {
        let mut s = Section::new(&format!("Models compared: {model} against {reference}"));
        s.text.push(format!(
            "The rule, fixed before the runs: at each point (κ, μ) and for each quantity, {model} agrees with \
             {reference} when the two differ by at most {AGREE_SIGMAS} combined standard errors \
             (√(σ_a² + σ_b²), block standard errors of `dem analyze`; for z_cm, {Z_BLOCKS} blocks of the \
             production stage's energy rows from the steady state on); otherwise the difference is given in standard errors and in percent \
             of {reference}'s value. No verdict without an error on both sides. KE_T and KE_R are the height \
             averages of `dem analyze`, S_z/S_x the ratio of the V_z and V_x variances, the skewness the \
             standardised one of V_z, T near the base the temperature of the lowest profile bin both beds have."
        ));
        let mut table = format!("| κ | μ | quantity | {reference} | {model} | verdict |\n|---|---|---|---|---|---|\n");
        let mut compared = 0;
        for &kappa in &study.kappas {
            for &mu in &study.mus {
                let (Some(a), Some(b)) = (get(reference, kappa, mu), get(model, kappa, mu)) else { continue };
                compared += 1;
                for q in QUANTITIES {
                    let (va, vb) = values(a, b, &run_dir(a), &run_dir(b), q);
                    let (Some(va), Some(vb)) = (va, vb) else { continue };
                    let c = verdict(va, vb);
                    let text = verdict_text(c);
                    let _ = writeln!(
                        table,
                        "| {} | {mu} | {q} | {} | {} | {text} |",
                        super::super::short(kappa),
                        super::pm(va.0, va.1),
                        super::pm(vb.0, vb.1)
                    );
                    let (diff, sig, pct) =
                        c.map_or((vb.0 - va.0, f64::NAN, f64::NAN), |c| (c.difference, c.sigmas, c.percent));
                    let _ = writeln!(
                        csv,
                        "{reference},{model},{kappa},{mu},{q},{},{},{},{},{diff},{sig},{pct},{}",
                        va.0,
                        va.1,
                        vb.0,
                        vb.1,
                        match c {
                            None => "undecided",
                            Some(c) if c.agrees => "agrees",
                            Some(_) => "differs",
                        }
                    );
                }
                if let (Some(pa), Some(pb)) = (&a.profiles, &b.profiles) {
                    let top = a.num("ke_height").unwrap_or(f64::INFINITY);
                    let line = match agreement_height(pa, pb, top) {
                        None => "no profile bins with errors below the reference's ke_height".to_string(),
                        Some(Err(())) => format!(
                            "the temperature profiles differ in the highest bin below the reference's ke_height = {top} d"
                        ),
                        Some(Ok(h)) => {
                            format!(
                                "the temperature profiles agree from h = {h} d up to the reference's ke_height = {top} d"
                            )
                        }
                    };
                    s.text.push(format!("{}, μ = {mu}: {line}.", kappa_label(kappa)));
                }
                for (d, name) in [(a, reference), (b, model)] {
                    let summary = d.run_summary.as_ref();
                    let event_driven =
                        summary.and_then(|v| v.get("engine")).and_then(Value::as_str) == Some("event-driven");
                    let tc = summary.and_then(|v| v.get("tc_fraction")).and_then(Value::as_f64);
                    let binary = if event_driven {
                        "— (every event-driven collision is binary)".to_string()
                    } else {
                        d.collisions
                            .as_ref()
                            .and_then(binary_fraction)
                            .map_or("— (no particle collision records)".into(), |f| format!("{f:.4}"))
                    };
                    s.text.push(format!(
                        "{}, μ = {mu}, {name}: TC collisions {}; binary among the recorded particle collisions {binary}.",
                        kappa_label(kappa),
                        tc.map_or("— (a soft contact has no TC model)".into(), |f| format!("{:.4}", f)),
                    ));
                }
                s.text.extend(height_table((reference, model), kappa, mu, (a, b), &mut by_height));
            }
        }
        if compared == 0 {
            s.text.push(format!("No point (κ, μ) has finished under both {reference} and {model}: nothing compared."));
        } else {
            s.text.push(table);
            quantity_figures(study, data, dir, reference, model, out, &mut s);
            collision_figures(study, data, reference, model, out, &mut s);
        }
        sections.push(s);
    }
    atomic_write(&out.join("model_comparison.csv"), csv.as_bytes()).map_err(|e| e.to_string())?;
    atomic_write(&out.join("compare-collisions-by-height.csv"), by_height.as_bytes()).map_err(|e| e.to_string())?;
    Ok(sections)
}

/// Each quantity against μ for both models at every κ (solid: the reference, dashed: the
/// model; error bars: one standard error).
fn quantity_figures(
    study: &crate::study::Study,
    data: &[Data],
    dir: &Path,
    reference: &str,
    model: &str,
    out: &Path,
    s: &mut Section,
) {
    for q in QUANTITIES {
        let mut series = Vec::new();
        for (c, &kappa) in study.kappas.iter().enumerate() {
            for (name, kind) in [(reference, SeriesKind::LineAndMarkers), (model, SeriesKind::DashedLine)] {
                let points: Vec<(f64, f64, f64)> = study
                    .mus
                    .iter()
                    .filter_map(|&mu| {
                        let d = data
                            .iter()
                            .find(|d| d.point.model == name && near(d.point.kappa, kappa) && near(d.point.mu, mu))?;
                        let run = crate::study::point_paths(dir, &d.point.name).run;
                        let value = if q == "t_near_base" {
                            // Each point's lowest bin (the table compares both at one height).
                            near_base_pair(d, d).map(|(x, _)| x)
                        } else {
                            quantity(d, &run, production_stage(d).as_deref(), q)
                        };
                        value.map(|(v, e)| (mu, v, e))
                    })
                    .collect();
                if points.is_empty() {
                    continue;
                }
                let label = format!("{name}, {}", kappa_label(kappa));
                series.push(Series::new(label, kind, points.iter().map(|p| (p.0, p.1)).collect()).with_color(c));
                series.push(super::error_bars(&points, c));
            }
        }
        if series.is_empty() {
            continue;
        }
        let fig = Figure {
            title: format!("{q} against mu: {reference} (solid) and {model} (dashed)"),
            x_label: "mu".into(),
            y_label: q.into(),
            series,
            legend: LegendPosition::UpperRight,
            ..Figure::default()
        };
        let caption = format!("{q} against μ per κ, {reference} solid, {model} dashed, error bars: standard errors");
        draw(fig, out, &format!("compare_{q}_{model}"), &caption, s);
    }
}

/// The fraction of the particle–particle records in `collisions` (`j` a particle id, not a
/// wall's name) marked binary.
fn binary_fraction(collisions: &Csv) -> Option<f64> {
    let (bi, ji) = (collisions.idx("binary")?, collisions.idx("j")?);
    let pairs: Vec<&Vec<String>> =
        collisions.rows.iter().filter(|r| r.get(ji).is_some_and(|j| j.parse::<u64>().is_ok())).collect();
    let binary = pairs.iter().filter(|r| matches!(r.get(bi).map(String::as_str), Some("true" | "1"))).count();
    (!pairs.is_empty()).then(|| binary as f64 / pairs.len() as f64)
}

/// β binned in log X (20 bins per decade pair from 1e-2 to 1e2) and the e_n histogram of the
/// particle–particle collisions of each model at the main μ, per κ.
fn collision_figures(
    study: &crate::study::Study,
    data: &[Data],
    reference: &str,
    model: &str,
    out: &Path,
    s: &mut Section,
) {
    let Some(mu) = super::main_mu(study) else { return };
    for &kappa in &study.kappas {
        let (mut beta, mut e_n) = (Vec::new(), Vec::new());
        for (c, name) in [reference, model].iter().enumerate() {
            let Some(d) =
                data.iter().find(|d| d.point.model == *name && near(d.point.kappa, kappa) && near(d.point.mu, mu))
            else {
                continue;
            };
            let Some(cs) = &d.collisions else { continue };
            let (Some(x), Some(b), Some(e), Some(ji)) =
                (cs.col("x"), cs.col("beta"), cs.col("e_n_measured"), cs.idx("j"))
            else {
                continue;
            };
            let pair = |r: usize| cs.rows[r].get(ji).is_some_and(|j| j.parse::<u64>().is_ok());
            let (bins, lo, hi) = (40usize, -2.0f64, 2.0f64);
            let mut sums = vec![(0.0f64, 0usize); bins];
            let mut hist = vec![0usize; 30];
            let mut pairs = 0usize;
            for r in 0..x.len() {
                if !pair(r) {
                    continue;
                }
                pairs += 1;
                if x[r] > 0.0 && b[r].is_finite() {
                    let k = ((x[r].log10() - lo) / (hi - lo) * bins as f64).floor();
                    if (0.0..bins as f64).contains(&k) {
                        sums[k as usize].0 += b[r];
                        sums[k as usize].1 += 1;
                    }
                }
                if e[r].is_finite() {
                    let k = (e[r] / 1.2 * hist.len() as f64).floor();
                    if (0.0..hist.len() as f64).contains(&k) {
                        hist[k as usize] += 1;
                    }
                }
            }
            let points: Vec<(f64, f64)> = sums
                .iter()
                .enumerate()
                .filter(|(_, (_, n))| *n >= 5)
                .map(|(k, (sum, n))| (10f64.powf(lo + (k as f64 + 0.5) * (hi - lo) / bins as f64), sum / *n as f64))
                .collect();
            if !points.is_empty() {
                beta.push(Series::new(*name, SeriesKind::LineAndMarkers, points).with_color(c));
            }
            if pairs > 0 {
                let width = 1.2 / hist.len() as f64;
                let density: Vec<(f64, f64)> = hist
                    .iter()
                    .enumerate()
                    .map(|(k, &n)| ((k as f64 + 0.5) * width, n as f64 / (pairs as f64 * width)))
                    .collect();
                e_n.push(Series::new(*name, SeriesKind::Line, density).with_color(c));
            }
        }
        let tag = format!("{model}_kappa{}_mu{mu}", super::super::short(kappa));
        if beta.is_empty() {
            s.text.push(format!(
                "β against X at {}, μ = {mu}: no particle collision records; left out.",
                kappa_label(kappa)
            ));
        } else {
            let fig = Figure {
                title: format!("mean beta in bins of X, {}, mu = {mu}", kappa_label(kappa)),
                x_label: "X = (7/2) mu (1 + e_n) v_n / v_s (log scale)".into(),
                y_label: "beta".into(),
                series: beta,
                log_x: true,
                legend: LegendPosition::LowerRight,
                ..Figure::default()
            };
            draw(
                fig,
                out,
                &format!("beta_x_{tag}"),
                &format!(
                    "β against X in the bed, {reference} and {model}, {}, μ = {mu} (bins of at least 5 particle collisions)",
                    kappa_label(kappa)
                ),
                s,
            );
        }
        if !e_n.is_empty() {
            let fig = Figure {
                title: format!("e_n of the particle collisions, {}, mu = {mu}", kappa_label(kappa)),
                x_label: "e_n measured".into(),
                y_label: "probability density".into(),
                series: e_n,
                legend: LegendPosition::UpperLeft,
                ..Figure::default()
            };
            draw(
                fig,
                out,
                &format!("e_n_{tag}"),
                &format!("distribution of e_n in the bed, {reference} and {model}, {}, μ = {mu}", kappa_label(kappa)),
                s,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule at its boundary: a difference of exactly 3 combined standard errors agrees, a
    /// hair more does not; the combined error is √(σ_a² + σ_b²) (3-4-5: 5).
    #[test]
    fn the_verdict_rule_at_its_boundary() {
        let at = verdict((10.0, 3.0), (25.0, 4.0)).unwrap();
        assert!(at.agrees, "{at:?}");
        assert_eq!(at.sigmas, 3.0);
        assert_eq!(at.difference, 15.0);
        assert_eq!(at.percent, 150.0);
        let past = verdict((10.0, 3.0), (25.000001, 4.0)).unwrap();
        assert!(!past.agrees && past.sigmas > 3.0);
        assert_eq!(verdict_text(Some(past)), "differs by 3.0 σ (+150.0 %)");
        let below = verdict((-2.0, 0.1), (-2.2, 0.0)).unwrap();
        assert!(below.agrees && (below.percent + 10.0).abs() < 1e-9, "{below:?}");
        assert!(verdict((1.0, f64::NAN), (1.0, 0.1)).is_none());
        assert_eq!(verdict_text(None), "undecided (no standard error)");
        // No error at all: only equality agrees.
        assert!(verdict((1.0, 0.0), (1.0, 0.0)).unwrap().agrees);
        assert!(!verdict((1.0, 0.0), (1.5, 0.0)).unwrap().agrees);
    }

    fn csv(header: &str, rows: &[&str]) -> Csv {
        Csv {
            header: header.split(',').map(str::to_string).collect(),
            rows: rows.iter().map(|r| r.split(',').map(str::to_string).collect()).collect(),
        }
    }

    /// Binning on constructed rows (base at 0.5, bins of 2): a height on a bin's lower edge
    /// falls in that bin, one a hair below in the bin under it (below the base: k = −1); wall
    /// rows and unreadable heights are left out; a gap leaves its bins out of the map (the
    /// table lists them empty). Soft file: non-binary counted, no TC column.
    #[test]
    fn heights_are_binned_from_the_base_with_lower_edges_inclusive() {
        let soft = csv(
            "step_begin,step_end,i,j,binary,regime,z",
            &[
                "1,2,0,1,true,sliding,0.5",        // k = 0 (on the base's edge)
                "1,2,0,2,false,sliding,2.4999999", // k = 0
                "1,2,0,3,true,rolling,2.5",        // k = 1 (on the edge)
                "1,2,4,5,false,sliding,0.4999",    // k = -1
                "1,2,6,base,false,sliding,0.6",    // a wall: left out
                "1,2,6,lid,true,sliding,30",       // a wall: left out
                "1,2,7,8,true,sliding,9.0",        // k = 4 (bins 2 and 3 empty)
                "1,2,7,9,true,sliding,nan",        // no height
                "1,2,7,10,true,sliding,",          // no height
            ],
        );
        let h = collisions_by_height(&soft, 0.5, 2.0).unwrap();
        assert!(!h.event_driven);
        assert_eq!(h.without_height, 2);
        let got: Vec<(i64, HeightCounts)> = h.bins.into_iter().collect();
        let c = |n, non_binary| HeightCounts { n, non_binary, tc: 0 };
        assert_eq!(got, vec![(-1, c(1, 1)), (0, c(2, 1)), (1, c(1, 0)), (4, c(1, 0))]);
        // The event-driven file: TC by the `tc` column (or the regime), every row binary.
        let event = csv(
            "time,i,j,binary,regime,tc,z",
            &["0.1,3,4,true,tc,true,1.0", "0.2,3,5,true,sliding,false,1.5", "0.3,3,base,true,tc,true,0.0"],
        );
        let h = collisions_by_height(&event, 0.0, 2.0).unwrap();
        assert!(h.event_driven);
        assert_eq!(h.bins.into_iter().collect::<Vec<_>>(), vec![(0, HeightCounts { n: 2, non_binary: 0, tc: 1 })]);
        // A file from before the `z` column.
        let old = csv("time,i,j,binary,regime,tc", &["0.1,3,4,true,tc,true"]);
        assert_eq!(collisions_by_height(&old, 0.0, 2.0).unwrap_err(), "no height column: rerun with this dem");
    }

    /// The binomial standard error sqrt(p(1-p)/n): 1 in 4 gives 0.25 ± sqrt(3/16/4); none for
    /// an empty bin; 0 for p = 0 or 1.
    #[test]
    fn binomial_fractions_and_errors() {
        let (p, e) = binomial(1, 4).unwrap();
        assert_eq!(p, 0.25);
        assert!((e - (0.25f64 * 0.75 / 4.0).sqrt()).abs() < 1e-15);
        assert_eq!(binomial(0, 0), None);
        assert_eq!(binomial(0, 7), Some((0.0, 0.0)));
        assert_eq!(binomial(7, 7), Some((1.0, 0.0)));
    }

    /// Block means: the mean of the blocks; the standard error of their spread.
    #[test]
    fn block_mean_of_known_blocks() {
        // Blocks of two: means 1, 2, 3, 4 (a 9th value left out).
        let v = [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 100.0];
        let (m, e) = block_mean(&v, 4);
        assert_eq!(m, 2.5);
        // Sample variance of 1..4 is 5/3; over 4 blocks.
        assert!((e - (5.0f64 / 3.0 / 4.0).sqrt()).abs() < 1e-15);
        let (m, e) = block_mean(&[2.0], 10);
        assert_eq!(m, 2.0);
        assert!(e.is_nan());
    }
}
