//! Starting a run from a file (`[particles] from`): the particles of a LAMMPS text dump (the
//! last frame, or the one of `from_step`) or of a CSV file with the dump's columns
//! (`id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz`), instead of the lattice.
//!
//! The file sets the particle count and the size range (`particles.count`, `diameter` and
//! `polydispersity` are overwritten so that the time step, the skin and the memory estimate see
//! the particles the run will have); masses come from `particles.density`. Every particle must
//! lie inside the box between the base and the lid; overlaps beyond the engine's limit are
//! refused when the simulation is built, as for any initial state.

use crate::csv_lines::CsvLines;
use crate::scenario::{Scenario, ScenarioError};
use dem_analysis::dump::{DumpReader, LineError, ReadOptions};
use dem_core::{Particle, Vec3};
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// The CSV columns a start file gives, in order.
pub const START_COLUMNS: &str = "id,radius,x,y,z,vx,vy,vz,omegax,omegay,omegaz";

/// Reads the start file of `scenario` if it names one (`particles.from`, a path relative to
/// `base_dir` unless absolute), checks it against the box and the walls, and fills
/// `particles.count`, `diameter`, `polydispersity` and the loaded particles. The path is made
/// absolute in the scenario, so that the resolved scenario written into a run directory reads
/// the same file from anywhere.
pub fn load(scenario: &mut Scenario, base_dir: Option<&Path>, source: &str) -> Result<(), ScenarioError> {
    let error = |message: String| ScenarioError::Inconsistent { source_name: source.into(), message };
    let Some(from) = scenario.particles.from.clone() else {
        if let Some(step) = scenario.particles.from_step {
            return Err(error(format!("particles.from_step = {step} needs particles.from (the file to start from)")));
        }
        return Ok(());
    };
    let mut path = PathBuf::from(&from);
    if path.is_relative()
        && let Some(dir) = base_dir
    {
        path = dir.join(path);
    }
    let path = std::path::absolute(&path).unwrap_or(path);
    let density = scenario.particles.density;
    let is_csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let particles = if is_csv {
        if let Some(step) = scenario.particles.from_step {
            return Err(error(format!(
                "particles.from_step = {step} names a frame, but {} is a CSV file (one state, no steps)",
                path.display()
            )));
        }
        read_csv(&path, density).map_err(error)?
    } else {
        read_dump(&path, scenario.particles.from_step, density, scenario).map_err(error)?
    };
    check_inside(&particles, scenario, &path).map_err(error)?;
    let (d_min, d_max) =
        particles.iter().map(|p| 2.0 * p.radius).fold((f64::INFINITY, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
    let p = &mut scenario.particles;
    p.count = particles.len();
    p.diameter = 0.5 * (d_min + d_max);
    p.polydispersity = (d_max - d_min) / (d_max + d_min);
    p.from = Some(path.display().to_string());
    p.loaded = Some(particles);
    Ok(())
}

/// The frame of `step` (or the last) of the LAMMPS text dump at `path`; its periodic box must
/// be the scenario's.
fn read_dump(path: &Path, step: Option<u64>, density: f64, scenario: &Scenario) -> Result<Vec<Particle>, String> {
    let file = open(path)?;
    let options = ReadOptions { density, ..ReadOptions::default() };
    let (mut chosen, mut first, mut last, mut frames) = (None, None, None, 0usize);
    for frame in DumpReader::new(BufReader::new(file), options) {
        let frame = frame.map_err(|e| format!("{}: {e}", path.display()))?;
        frames += 1;
        first.get_or_insert(frame.timestep);
        last = Some(frame.timestep);
        match step {
            Some(s) if frame.timestep == s => {
                chosen = Some(frame);
                break;
            }
            Some(_) => {}
            None => chosen = Some(frame),
        }
    }
    let frame = match (chosen, step) {
        (Some(frame), _) => frame,
        (None, None) => return Err(format!("{}: no frame (an empty dump)", path.display())),
        (None, Some(s)) => {
            return Err(format!(
                "{}: no frame of step {s} (particles.from_step); its {frames} frames run from step {} to {}",
                path.display(),
                first.unwrap_or(0),
                last.unwrap_or(0)
            ));
        }
    };
    if frame.particles.is_empty() {
        return Err(format!("{}: the frame of step {} holds no particle", path.display(), frame.timestep));
    }
    let size = frame.bounds.lengths();
    let (lx, ly) = (scenario.domain.lx, scenario.domain.ly);
    if (size[0] - lx).abs() > 1e-9 * lx || (size[1] - ly).abs() > 1e-9 * ly {
        return Err(format!(
            "{}: the frame of step {} has a box of {} × {}, the scenario's box is {lx} × {ly} (box.lx, box.ly)",
            path.display(),
            frame.timestep,
            size[0],
            size[1]
        ));
    }
    // Into the scenario's box, whose periodic axes start at 0.
    let shift = Vec3::new(frame.bounds.lo[0], frame.bounds.lo[1], 0.0);
    Ok(frame.particles.into_iter().map(|p| Particle { position: p.position - shift, ..p }).collect())
}

fn open(path: &Path) -> Result<std::fs::File, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read {} (particles.from): {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("{} (particles.from) is not a regular file", path.display()));
    }
    std::fs::File::open(path).map_err(|e| format!("cannot read {} (particles.from): {e}", path.display()))
}

/// The particles of a CSV start file ([`START_COLUMNS`], a header line first).
fn read_csv(path: &Path, density: f64) -> Result<Vec<Particle>, String> {
    let file = open(path)?;
    let mut lines = CsvLines::new(file);
    let at = |e: LineError| format!("{}: {e}", path.display());
    let header = lines.header().map_err(at)?.map(|h| h.join(",").trim().to_string()).unwrap_or_default();
    if header != START_COLUMNS {
        return Err(format!(
            "{}: line 1: the header is `{}`; a start file's header is `{START_COLUMNS}`",
            path.display(),
            excerpt(&header)
        ));
    }
    let mut particles = Vec::new();
    while let Some((line_number, fields)) = lines.next_record().map_err(at)? {
        if is_blank(&fields) {
            continue;
        }
        let fields: Vec<&str> = fields.into_iter().map(str::trim).collect();
        if fields.len() != 11 {
            return Err(format!("{}: line {line_number}: {} fields, the header has 11", path.display(), fields.len()));
        }
        let id: u64 = fields[0].parse().map_err(|_| {
            format!("{}: line {line_number}: id `{}` is not a non-negative integer", path.display(), excerpt(fields[0]))
        })?;
        let mut values = [0.0f64; 10];
        for (k, (value, name)) in values.iter_mut().zip(START_COLUMNS.split(',').skip(1)).enumerate() {
            *value = fields[k + 1].parse().ok().filter(|v: &f64| v.is_finite()).ok_or_else(|| {
                format!(
                    "{}: line {line_number}: {name} `{}` is not a finite number",
                    path.display(),
                    excerpt(fields[k + 1])
                )
            })?;
        }
        let radius = values[0];
        if radius <= 0.0 {
            return Err(format!("{}: line {line_number}: radius {radius} is not > 0", path.display()));
        }
        let mass = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        let mut p = Particle::solid_sphere(
            id,
            Vec3::new(values[1], values[2], values[3]),
            Vec3::new(values[4], values[5], values[6]),
            radius,
            mass,
        );
        p.angular_velocity = Vec3::new(values[7], values[8], values[9]);
        particles.push(p);
    }
    if particles.is_empty() {
        return Err(format!("{}: no particle (a header only)", path.display()));
    }
    Ok(particles)
}

/// Every particle's centre above the base (at its height at time 0) and below the lid, by more
/// than its radius less the engine's overlap limit: otherwise it starts escaped or overlapping.
fn check_inside(particles: &[Particle], s: &Scenario, path: &Path) -> Result<(), String> {
    let base = s.base.height + s.base.amplitude * s.base.phase.sin();
    for p in particles {
        let z = p.position.z;
        let limit = p.radius * (1.0 - 2.0 * dem_core::MAX_OVERLAP_FRACTION);
        // Positions are finite: both readers refuse anything else.
        if z - base <= limit || s.lid.height - z <= limit {
            return Err(format!(
                "{}: particle {} at z = {z} (radius {}) is not inside the container: the base is at z = {base} at time 0 and the lid at {} (base.height, lid.height)",
                path.display(),
                p.id,
                p.radius,
                s.lid.height
            ));
        }
    }
    Ok(())
}

/// At most 40 characters of `text`, for messages.
fn excerpt(text: &str) -> String {
    let cut: String = text.chars().take(40).collect();
    if cut.len() < text.len() { format!("{cut}…") } else { cut }
}

/// Whether the `fields` of a line are a blank line (nothing but white space).
fn is_blank(fields: &[&str]) -> bool {
    matches!(fields, [only] if only.trim().is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;
    /// Writes `text` as a start file and reads it.
    fn read_start(name: &str, text: &str) -> Result<Vec<Particle>, String> {
        let dir = std::env::temp_dir().join(format!("dem-start-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let result = read_csv(&path, 2.0);
        std::fs::remove_file(&path).unwrap();
        result
    }

    #[test]
    fn a_start_file_is_read_with_blank_lines_spaces_and_crlf() {
        let text = format!("{START_COLUMNS} \r\n\r\n 4 , 0.5,1,2,3 ,-1,0,1,0.25,0,-2\r\n   \n9,0.25,5,5,5,0,0,0,0,0,0");
        let p = read_start("good.csv", &text).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!((p[0].id, p[1].id), (4, 9));
        assert_eq!(p[0].radius, 0.5);
        assert_eq!(p[0].position, Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(p[0].velocity, Vec3::new(-1.0, 0.0, 1.0));
        assert_eq!(p[0].angular_velocity, Vec3::new(0.25, 0.0, -2.0));
        // m = ρ 4/3 π r³ with ρ = 2.
        assert!((p[1].mass() - 2.0 * 4.0 / 3.0 * std::f64::consts::PI / 64.0).abs() < 1e-15);
    }

    #[test]
    fn a_malformed_start_file_is_refused_with_its_file_and_line() {
        let h = START_COLUMNS;
        let cases = [
            (
                format!("{h}\n1,0.5,1,1,1,0,0,0,0,0,0\n\n2,0.5,1,1,1,0,0,0,0,0\n"),
                "line 4: 10 fields, the header has 11",
            ),
            (format!("{h}\n1,0.5,1,1,1,0,0,0,0,0,0,0\n"), "line 2: 12 fields, the header has 11"),
            (format!("{h}\n1,0.5,1,1,\"1\",0,0,0,0,0,0\n"), "line 2: z `\"1\"` is not a finite number"),
            (format!("{h}\n1,0.5,1,1,\"1,5\",0,0,0,0,0\n"), "line 2: z `\"1` is not a finite number"),
            (format!("{h}\n\n\n1,0.5,abc,1,1,0,0,0,0,0,0\n"), "line 4: x `abc` is not a finite number"),
            (format!("{h}\n-1,0.5,1,1,1,0,0,0,0,0,0\n"), "line 2: id `-1` is not a non-negative integer"),
            (format!("{h}\n1,0,1,1,1,0,0,0,0,0,0\n"), "line 2: radius 0 is not > 0"),
            (format!("\n{h}\n1,0.5,1,1,1,0,0,0,0,0,0\n"), "line 1: the header is ``"),
            (format!("\"{h}\"\n"), "line 1: the header is `\"id,radius"),
            (format!("{h}\n\n"), "no particle (a header only)"),
            (format!("{h}\n{}\n", "1".repeat(dem_analysis::dump::MAX_LINE_BYTES)), "line 2: longer than 65536 bytes"),
        ];
        for (k, (text, expected)) in cases.iter().enumerate() {
            let name = format!("bad{k}.csv");
            let e = read_start(&name, text).unwrap_err();
            assert!(e.contains(&name) && e.contains(expected), "case {k}: expected `{expected}` in `{e}`");
        }
    }
}
