//! End-to-end tests of `dem analyze`: a short real run, a hand-written LAMMPS-style dump of one
//! known collision, and bad inputs.

mod support;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-analyze-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Header and rows of a CSV file.
fn parse_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
    (header, rows)
}

fn column(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<f64> {
    let k = header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name} in {header:?}"));
    rows.iter().map(|r| r[k].parse().unwrap()).collect()
}

fn assert_columns(path: &Path, columns: &[&str]) {
    let (header, _) = parse_csv(path);
    for c in columns {
        assert!(header.iter().any(|h| h == c), "{} lacks column {c}: {header:?}", path.display());
    }
}

const N: f64 = 400.0;
const L: f64 = 10.0;

/// A short real run (400 particles in a 10 d x 10 d box, 0.3 cycles at t_c/10, a frame every
/// 30 steps), then `dem analyze DIR`: every file, the contract's columns and keys, and two
/// exact checks of the profiles.
#[test]
fn analyze_a_short_run() {
    let dir = scratch("run");
    let run = dir.join("run");
    let o = dem()
        .args(["run", "--quiet"])
        .args(["--set", "particles.count=400", "--set", "box.lx=10", "--set", "box.ly=10"])
        .args(["--set", "stages.0.cycles=0.3", "--set", "output.dump_every=30", "--set", "output.energy_every=30"])
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = dem().args(["analyze", "--quiet"]).arg(&run).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = run.join("analysis");

    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let figures: Vec<String> =
        summary["figures"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().to_string()).collect();
    for name in ["profile_phi", "profile_temperature", "profile_pressure", "velocity_distributions"] {
        assert!(figures.iter().any(|f| f == name), "{figures:?}");
    }
    for name in ["collisions_beta_x", "collisions_psi2_psi1", "cn_distribution", "regime_fractions"] {
        assert!(figures.iter().any(|f| f == name), "{figures:?}");
    }
    for f in &figures {
        for ext in ["png", "svg"] {
            let p = out.join(format!("{f}.{ext}"));
            assert!(std::fs::metadata(&p).map(|m| m.len() > 0).unwrap_or(false), "{} missing", p.display());
        }
    }

    let mut profile_columns = vec!["h"];
    let base =
        ["phi", "T", "T_R", "sigma_xx", "sigma_yy", "sigma_zz", "sigma_zz_paper", "p", "p_paper", "weight_above"];
    let errs: Vec<String> = base.iter().map(|c| format!("{c}_err")).collect();
    profile_columns.extend(base);
    profile_columns.extend(errs.iter().map(String::as_str));
    assert_columns(&out.join("profiles.csv"), &profile_columns);
    assert_columns(&out.join("distributions.csv"), &["quantity", "bin_center", "density"]);
    assert_columns(&out.join("frames.csv"), &["step", "time", "base_z", "ke_trans", "used"]);
    assert_columns(
        &out.join("collisions.csv"),
        &[
            "step_begin",
            "step_end",
            "i",
            "j",
            "binary",
            "v_n",
            "v_s",
            "v_s_post",
            "beta",
            "psi1",
            "psi2",
            "x",
            "regime",
        ],
    );

    // Distributions: each quantity present, each density integrating to 1.
    let (header, rows) = parse_csv(&out.join("distributions.csv"));
    for q in ["vx", "vy", "vz", "omegax", "omegay", "omegaz"] {
        let of: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == q).collect();
        assert!(of.len() > 10, "{q}: {} rows", of.len());
        let x: Vec<f64> = of.iter().map(|r| r[1].parse().unwrap()).collect();
        let p: Vec<f64> = of.iter().map(|r| r[2].parse().unwrap()).collect();
        let integral: f64 = p.iter().sum::<f64>() * (x[1] - x[0]);
        assert!((integral - 1.0).abs() < 1e-9, "{q}: {integral} ({header:?})");
    }

    // Collisions: wall contacts name the base in j; every regime is unclassified.
    let (header, rows) = parse_csv(&out.join("collisions.csv"));
    assert!(!rows.is_empty());
    let (ki, kj, kr) = (
        header.iter().position(|h| h == "i").unwrap(),
        header.iter().position(|h| h == "j").unwrap(),
        header.iter().position(|h| h == "regime").unwrap(),
    );
    for r in &rows {
        assert_eq!(r[kr], "unclassified");
        assert!(r[ki].parse::<u64>().is_ok(), "{r:?}");
        assert!(r[kj] == "base" || r[kj].parse::<u64>().is_ok(), "{r:?}");
    }
    assert_eq!(summary["n_collisions"].as_u64().unwrap() as usize, rows.len());

    // Summary keys: finite values where a value must exist, an `_err` for each.
    for key in [
        "ke_t",
        "ke_r",
        "ke_height",
        "ke_t_number_weighted",
        "ke_r_number_weighted",
        "s_x",
        "s_y",
        "s_z",
        "skew_vz_paper",
        "skew_vz_std",
        "s_omega_x",
        "s_omega_y",
        "s_omega_z",
        "cn_mean",
    ] {
        let v = summary[key].as_f64().unwrap_or_else(|| panic!("{key}: {}", summary[key]));
        assert!(v.is_finite(), "{key}");
        let e = &summary[format!("{key}_err")];
        assert!(e.is_null() || e.as_f64().is_some_and(f64::is_finite), "{key}_err: {e}");
    }
    assert!(summary["ke_t_err"].as_f64().is_some(), "8 blocks give an error: {}", summary["ke_t_err"]);
    for key in ["n_collisions", "steady_state_step", "regime_fractions"] {
        assert!(summary.get(key).is_some(), "{key}");
        assert!(summary.get(format!("{key}_err")).is_some(), "{key}_err");
    }
    assert!(summary["steady_state_step"].is_null() || summary["steady_state_step"].as_u64().is_some());
    assert!(summary["ke_definition"].as_str().unwrap().contains("height-averaged"));
    assert!(summary["notes"].as_array().is_some());
    // The run directory holds dem run's in-run collisions.csv: the fractions come from its
    // force-history regimes (the dump-detected collisions themselves stay unclassified).
    let fractions = summary["regime_fractions"].as_object().unwrap();
    let total: f64 = fractions.values().map(|v| v.as_f64().unwrap()).sum();
    assert!((total - 1.0).abs() < 1e-9 && !fractions.contains_key("unclassified"), "{fractions:?}");

    // phi integrates over h to the particle volume per unit area, N (pi d^3/6)/(lx ly).
    let (header, rows) = parse_csv(&out.join("profiles.csv"));
    let h = column(&header, &rows, "h");
    let phi = column(&header, &rows, "phi");
    let dz = 2.0 * h[0];
    let integral: f64 = phi.iter().sum::<f64>() * dz;
    let expected = N * std::f64::consts::PI / 6.0 / (L * L);
    assert!((integral / expected - 1.0).abs() < 1e-6, "{integral} vs {expected}");
    // The weight above the lowest bin, averaged over the bin, lies between the weight of the
    // particles not in it and the total weight per unit area N m g/(lx ly) (m = g = 1).
    let weight = column(&header, &rows, "weight_above")[0];
    let n0 = column(&header, &rows, "n")[0];
    let total = N / (L * L);
    assert!(weight <= total * (1.0 + 1e-9) && weight >= (N - n0) / (L * L) * (1.0 - 1e-9), "{weight} {n0}");
    assert!((weight / total - 1.0).abs() < 0.25, "{weight} vs {total}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One atom of a hand-written frame: id, position, velocity, angular velocity.
type Atom = (u64, [f64; 3], [f64; 3], [f64; 3]);

/// A run of two stages with different time steps and a phase-shifted base: the time and
/// base height `dem analyze` gives each frame (frames.csv) are those `dem run` wrote in
/// energy.csv at the same step.
#[test]
fn stage_times_match_the_run() {
    let dir = scratch("stages");
    let scenario = dir.join("two.toml");
    std::fs::write(
        &scenario,
        "name = \"two\"\n[particles]\ncount = 100\n[box]\nlx = 5.0\nly = 5.0\n[base]\namplitude = 0.3\nphase = 0.7\n\
         [[stages]]\nname = \"a\"\ndt_over_tc = 10\nsteps = 300\n[[stages]]\nname = \"b\"\ndt_over_tc = 20\nsteps = 600\n\
         [output]\nenergy_every = 30\ndump_every = 30\n",
    )
    .unwrap();
    let run = dir.join("run");
    let o = dem().args(["run", "--quiet"]).arg(&scenario).arg("--out").arg(&run).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.join("analysis");
    let o = dem().args(["analyze", "--quiet"]).arg(&run).arg("--out").arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let (eh, erows) = parse_csv(&run.join("energy.csv"));
    let (fh, frows) = parse_csv(&out.join("frames.csv"));
    assert_eq!(frows.len(), 30, "{frows:?}");
    let (e_step, e_time, e_z) =
        (column(&eh, &erows, "step"), column(&eh, &erows, "time"), column(&eh, &erows, "base_z"));
    let (f_step, f_time, f_z) =
        (column(&fh, &frows, "step"), column(&fh, &frows, "time"), column(&fh, &frows, "base_z"));
    let (f_ke, e_ke) = (column(&fh, &frows, "ke_trans"), column(&eh, &erows, "ke_trans"));
    for k in 0..frows.len() {
        let j = e_step.iter().position(|&s| s == f_step[k]).unwrap_or_else(|| panic!("step {}", f_step[k]));
        assert!(
            (f_time[k] - e_time[j]).abs() <= 1e-12 * e_time[j],
            "step {}: {} vs {}",
            f_step[k],
            f_time[k],
            e_time[j]
        );
        assert!((f_z[k] - e_z[j]).abs() < 1e-9, "step {}: {} vs {}", f_step[k], f_z[k], e_z[j]);
        assert!((f_ke[k] - e_ke[j]).abs() <= 1e-9 * e_ke[j].abs().max(1e-12), "step {}", f_step[k]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A LAMMPS-style frame (no radius column) of particles (id, x, v, omega).
fn lammps_frame(step: u64, atoms: &[Atom]) -> String {
    let mut s = format!("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{}\n", atoms.len());
    s.push_str("ITEM: BOX BOUNDS pp pp ff\n0 10\n0 10\n0 20\nITEM: ATOMS id x y z vx vy vz omegax omegay omegaz\n");
    for (id, x, v, w) in atoms {
        s.push_str(&format!("{id} {} {} {} {} {} {} {} {} {}\n", x[0], x[1], x[2], v[0], v[1], v[2], w[0], w[1], w[2]));
    }
    s
}

/// Two unit spheres collide obliquely across two frames: before, 1 moves up at 1 and 2 down at
/// 1 with a sideways 1 (v_n = 2, v_s = 1, within the shell); after, the normal velocity is
/// reversed with e = 0.9 and both spin at 1.2 about y, leaving a reversed slip of 0.4
/// (beta = 0.4, psi1 = 0.75, X = 6.825).
#[test]
fn analyze_a_known_collision() {
    let dir = scratch("known");
    let dump = dir.join("pair.lammpstrj");
    let w = [0.0, 1.2, 0.0];
    let text =
        lammps_frame(
            100,
            &[(1, [5.0, 5.0, 5.0], [0.0, 0.0, 1.0], [0.0; 3]), (2, [5.0, 5.0, 6.005], [1.0, 0.0, -1.0], [0.0; 3])],
        ) + &lammps_frame(101, &[(1, [5.0, 5.0, 5.0], [0.1, 0.0, -0.9], w), (2, [5.0, 5.0, 6.02], [0.9, 0.0, 0.9], w)]);
    std::fs::write(&dump, text).unwrap();
    let out = dir.join("out");
    let o = dem()
        .args(["analyze", "--quiet", "--dt", "0.001", "--base-amplitude", "0", "--kappa", "0.75", "--mu", "0.5"])
        .args(["--en", "0.95", "--diameter", "1"])
        .arg(&dump)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let (header, rows) = parse_csv(&out.join("collisions.csv"));
    assert_eq!(rows.len(), 1, "{rows:?}");
    let get = |name: &str| column(&header, &rows, name)[0];
    let field = |name: &str| rows[0][header.iter().position(|h| h == name).unwrap()].clone();
    assert_eq!((field("i"), field("j"), field("binary")), ("1".to_string(), "2".to_string(), "true".to_string()));
    assert_eq!((get("step_begin"), get("step_end")), (100.0, 101.0));
    for (name, want) in
        [("v_n", 2.0), ("v_s", 1.0), ("v_s_post", -0.4), ("beta", 0.4), ("psi1", 0.75), ("psi2", -0.3), ("x", 6.825)]
    {
        assert!((get(name) - want).abs() < 1e-9, "{name} = {} (want {want})", get(name));
    }
    assert!((get("e_n_measured") - 0.9).abs() < 1e-9);
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["n_collisions"], 1);
    // Two frames: no steady state can be detected, and the note says so.
    assert!(summary["steady_state_step"].is_null());
    let notes = summary["notes"].to_string();
    assert!(notes.contains("steady state not reached"), "{notes}");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn failure(args: &[&str], path: &Path) -> String {
    let o = dem().arg("analyze").args(args).arg(path).output().unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?} {}: {e}", path.display());
    assert!(!e.contains("panicked"), "{e}");
    e
}

/// Missing and malformed dumps, missing or contradictory base information: exit status 1
/// with a message naming the problem.
#[test]
fn bad_inputs() {
    let dir = scratch("bad");
    let missing = dir.join("missing.lammpstrj");
    let e = failure(&["--base-amplitude", "0"], &missing);
    assert!(e.contains("cannot read") && e.contains("missing.lammpstrj"), "{e}");

    let good = lammps_frame(0, &[(1, [5.0, 5.0, 5.0], [0.0; 3], [0.0; 3])]);
    let malformed = dir.join("malformed.lammpstrj");
    std::fs::write(&malformed, good.replace("5 5 5 0 0 0", "5 5 five 0 0 0")).unwrap();
    let e = failure(&["--base-amplitude", "0"], &malformed);
    assert!(e.contains("malformed.lammpstrj") && e.contains("line 10"), "{e}");

    let truncated = dir.join("truncated.lammpstrj");
    std::fs::write(&truncated, good.lines().take(6).collect::<Vec<_>>().join("\n")).unwrap();
    let e = failure(&["--base-amplitude", "0"], &truncated);
    assert!(e.contains("truncated.lammpstrj") && e.contains("line 7"), "{e}");

    let empty = dir.join("empty.lammpstrj");
    std::fs::write(&empty, "").unwrap();
    let e = failure(&["--base-amplitude", "0"], &empty);
    assert!(e.contains("no frames"), "{e}");

    let ok = dir.join("ok.lammpstrj");
    std::fs::write(&ok, &good).unwrap();
    let e = failure(&[], &ok);
    assert!(e.contains("no base information") && e.contains("--base-amplitude"), "{e}");
    let e = failure(&["--base-amplitude", "0.3"], &ok);
    assert!(e.contains("--base-frequency"), "{e}");
    // A moving base needs the time: the dump has no ITEM: TIME and no --dt is given.
    let e = failure(&["--base-amplitude", "0.3", "--base-frequency", "2"], &ok);
    assert!(e.contains("--dt"), "{e}");
    let e = failure(&["--base-amplitude", "0", "--en", "1.5"], &ok);
    assert!(e.contains("--en"), "{e}");
    let scenario = dir.join("s.toml");
    std::fs::write(&scenario, "name = \"s\"\n").unwrap();
    let e = failure(&["--scenario", scenario.to_str().unwrap(), "--dt", "0.001"], &ok);
    assert!(e.contains("inconsistent options") && e.contains("--dt"), "{e}");

    // A run directory's scenario.toml is refused together with options, unless --no-scenario.
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("scenario.toml"), "name = \"s\"\n").unwrap();
    std::fs::write(run.join("dump.0.lammpstrj"), &good).unwrap();
    let e = failure(&["--kappa", "0.3"], &run);
    assert!(e.contains("inconsistent options") && e.contains("--kappa") && e.contains("--no-scenario"), "{e}");
    let o = dem().args(["analyze", "--quiet", "--no-scenario", "--base-amplitude", "0"]).arg(&run).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(run.join("analysis").join("summary.json").is_file());

    let no_dumps = dir.join("no-dumps");
    std::fs::create_dir_all(&no_dumps).unwrap();
    let e = failure(&["--base-amplitude", "0"], &no_dumps);
    assert!(e.contains("no dump files"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One case of tests/bad_analyze: the expected message, the arguments, the input, and the
/// files to create.
struct BadCase {
    error: String,
    args: Vec<String>,
    input: String,
    /// (path, size): sparse files of zeros.
    sparse: Vec<(String, u64)>,
    /// (path, count, z): `count` one-atom frames, the atom at height `z`.
    frames: Vec<(String, usize, f64)>,
    /// (path, count, byte): bytes appended after the file's text.
    append: Vec<(String, usize, u8)>,
    files: Vec<(String, String)>,
}

fn parse_case(text: &str) -> BadCase {
    let mut case = BadCase {
        error: String::new(),
        args: Vec::new(),
        input: String::new(),
        sparse: Vec::new(),
        frames: Vec::new(),
        append: Vec::new(),
        files: Vec::new(),
    };
    for line in text.split_inclusive('\n') {
        if let Some(path) = line.strip_prefix("--- ") {
            case.files.push((path.trim().to_string(), String::new()));
        } else if let Some((_, body)) = case.files.last_mut() {
            body.push_str(line);
        } else if let Some(v) = line.strip_prefix("# error: ") {
            case.error = v.trim().to_string();
        } else if let Some(v) = line.strip_prefix("# args:") {
            case.args = v.split_whitespace().map(str::to_string).collect();
        } else if let Some(v) = line.strip_prefix("# input: ") {
            case.input = v.trim().to_string();
        } else if let Some(v) = line.strip_prefix("# sparse: ") {
            let w: Vec<&str> = v.split_whitespace().collect();
            case.sparse.push((w[0].to_string(), w[1].parse().unwrap()));
        } else if let Some(v) = line.strip_prefix("# frames: ") {
            let w: Vec<&str> = v.split_whitespace().collect();
            case.frames.push((w[0].to_string(), w[1].parse().unwrap(), w[2].parse().unwrap()));
        } else if let Some(v) = line.strip_prefix("# append: ") {
            let w: Vec<&str> = v.split_whitespace().collect();
            case.append.push((w[0].to_string(), w[1].parse().unwrap(), w[2].as_bytes()[0]));
        } else {
            assert!(line.starts_with('#'), "unexpected line before the files: {line:?}");
        }
    }
    assert!(!case.error.is_empty() && !case.input.is_empty(), "a case needs `# error:` and `# input:`");
    case
}

/// Every case in tests/bad_analyze (one per class of bad input: devices, endless lines,
/// option limits, atoms outside the box or not finite, frames out of order, a box unlike the
/// scenario's, bad rows of energy.csv, piles of overlapping atoms, non-finite times) is refused
/// with exit status 1 and the message its `# error:` line gives, under a 2 GB memory cap,
/// without writing an output directory.
#[test]
fn bad_analyze_inputs_are_refused_with_their_message() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_analyze");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 12, "{} bad analyze cases", files.len());
    let mut failures = Vec::new();
    for file in &files {
        let case = parse_case(&std::fs::read_to_string(file).unwrap());
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let work = scratch(&format!("bad-{name}"));
        for (path, body) in &case.files {
            let p = work.join(path);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, body).unwrap();
        }
        for (path, size) in &case.sparse {
            std::fs::File::create(work.join(path)).unwrap().set_len(*size).unwrap();
        }
        for (path, count, z) in &case.frames {
            let mut text = String::new();
            for k in 0..*count {
                text.push_str(&lammps_frame(k as u64, &[(1, [5.0, 5.0, *z], [0.0; 3], [0.0; 3])]));
            }
            std::fs::write(work.join(path), text).unwrap();
        }
        for (path, count, byte) in &case.append {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new().append(true).open(work.join(path)).unwrap();
            f.write_all(&vec![*byte; *count]).unwrap();
        }
        let input = if case.input.starts_with('/') { PathBuf::from(&case.input) } else { work.join(&case.input) };
        let out = work.join("out");
        let mut args: Vec<&std::ffi::OsStr> = vec!["analyze".as_ref(), "--quiet".as_ref()];
        args.extend(case.args.iter().map(std::ffi::OsStr::new));
        args.extend([input.as_os_str(), "--out".as_ref(), out.as_os_str()]);
        // Under a 2 GB address-space cap (an allocation blow-up fails instead of eating the
        // machine) and a time limit (a hang fails instead of never ending).
        let o = support::dem_capped(args, &work, 2_000_000, std::time::Duration::from_secs(60));
        let msg = &o.stderr;
        if o.code != Some(1) || !msg.contains(&case.error) || msg.contains("panicked") {
            failures.push(format!("{name}: expected '{}', got {o}: {msg}", case.error));
        }
        if out.exists() {
            failures.push(format!("{name}: an output directory was created"));
        }
        std::fs::remove_dir_all(&work).unwrap();
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Every file of `dir` (names sorted) with its bytes.
fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

/// Two analyses of the same run directory give the same bytes in every file (CSV, JSON, PNG,
/// SVG). The run has hundreds of collisions, many ending at the same frame, whose order in
/// collisions.csv (and so in the beta-X figures) used to follow a hash map's per-process order.
#[test]
fn analyses_are_byte_identical() {
    let dir = scratch("identical");
    let run = dir.join("run");
    let o = dem()
        .args(["run", "--quiet"])
        .args(["--set", "particles.count=100", "--set", "box.lx=5", "--set", "box.ly=5"])
        .args(["--set", "stages.0.cycles=2", "--set", "output.dump_every=200", "--set", "output.energy_every=100"])
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut outputs = Vec::new();
    for k in 0..2 {
        let out = dir.join(format!("analysis-{k}"));
        let o = dem().args(["analyze", "--quiet"]).arg(&run).arg("--out").arg(&out).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        outputs.push(files_of(&out));
    }
    let (header, rows) = parse_csv(&dir.join("analysis-0/collisions.csv"));
    assert!(rows.len() > 100, "{} collisions", rows.len());
    // Rows by step_end, then pairs by (i, j), then base collisions by particle.
    let (ke, ki, kj) = (
        header.iter().position(|h| h == "step_end").unwrap(),
        header.iter().position(|h| h == "i").unwrap(),
        header.iter().position(|h| h == "j").unwrap(),
    );
    let key = |r: &Vec<String>| {
        let base = r[kj] == "base";
        let i: u64 = r[ki].parse().unwrap();
        (r[ke].parse::<u64>().unwrap(), base, i, if base { 0 } else { r[kj].parse().unwrap() })
    };
    assert!(rows.windows(2).all(|w| key(&w[0]) < key(&w[1])), "collisions.csv is not in (step_end, i, j) order");
    assert_eq!(outputs[0].len(), outputs[1].len());
    for ((name_a, a), (name_b, b)) in outputs[0].iter().zip(&outputs[1]) {
        assert_eq!(name_a, name_b);
        assert!(a == b, "{name_a} differs between two analyses of the same run");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// LAMMPS writes the last frame of a run again as the first of the next: a frame at the time
/// step of the frame before is left out (noted in summary.json), and the analysis is the same,
/// byte for byte, as without it. Frames going back in time are refused
/// (tests/bad_analyze/17, 18).
#[test]
fn repeated_frames_are_left_out() {
    let dir = scratch("repeated");
    let atoms = |k: u64| -> Vec<Atom> {
        let t = k as f64 * 0.01;
        vec![
            (1, [5.0, 5.0, 5.0 + t], [0.0, 0.0, 1.0], [0.0; 3]),
            (2, [2.0 + t, 2.0, 0.55], [1.0, 0.0, 0.0], [0.0, 0.0, 0.5]),
            (3, [7.0, 7.0, 3.0 - t], [0.0, 0.0, -1.0], [0.3; 3]),
        ]
    };
    let frames = |range: std::ops::Range<u64>| range.map(|k| lammps_frame(100 * k, &atoms(k))).collect::<String>();
    let with = dir.join("with");
    let without = dir.join("without");
    for d in [&with, &without] {
        std::fs::create_dir_all(d.join("dumps")).unwrap();
        std::fs::write(d.join("dumps/dump.a.lammpstrj"), frames(0..6)).unwrap();
    }
    std::fs::write(with.join("dumps/dump.b.lammpstrj"), frames(5..12)).unwrap();
    std::fs::write(without.join("dumps/dump.b.lammpstrj"), frames(6..12)).unwrap();
    let mut outputs = Vec::new();
    for d in [&with, &without] {
        let o = dem().args(["analyze", "--quiet", "--base-amplitude", "0"]).arg(d).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        outputs.push(files_of(&d.join("analysis")));
    }
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(with.join("analysis/summary.json")).unwrap()).unwrap();
    let notes = summary["notes"].to_string();
    assert!(notes.contains("1 frame(s) at the time step of the frame before were left out"), "{notes}");
    assert!(notes.contains("dump.b.lammpstrj, time step 500"), "{notes}");
    assert_eq!(summary["frames_total"], 12);
    for ((name, a), (_, b)) in outputs[0].iter().zip(&outputs[1]) {
        if name != "summary.json" {
            assert!(a == b, "{name} differs");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The built-in LSD registered by a program of its own under another name, `lsd-copy`: `dem`
/// does not know it.
struct LsdCopy;

impl dem_scenario::registry::ScenarioModel for LsdCopy {
    const NAME: &'static str = "lsd-copy";
    const WALL_KEYS: &'static [&'static str] =
        <dem_scenario::registry::Lsd as dem_scenario::registry::ScenarioModel>::WALL_KEYS;
    type Model = dem_contact::LinearSpringDashpot;
    type Parameters = dem_scenario::registry::NoParameters;

    fn laws(
        s: &dem_scenario::scenario::Scenario,
        p: &Self::Parameters,
        source: &str,
    ) -> Result<dem_scenario::registry::Laws<Self::Model>, dem_scenario::scenario::ScenarioError> {
        <dem_scenario::registry::Lsd as dem_scenario::registry::ScenarioModel>::laws(s, p, source)
    }
}

/// A run of a law `dem` does not register (run by a program that does, through the scenario
/// library) is analysed from its scenario.toml and the time steps its summary.json recorded:
/// the same law under its built-in name, run by `dem`, gives the same frames and profiles byte
/// for byte, and the analysis says where its time steps came from.
#[test]
fn a_run_of_an_unregistered_law_is_analysed_from_its_summary() {
    let dir = scratch("unregistered");
    let scenario = dir.join("two.toml");
    let text = |model: &str| {
        format!(
            "name = \"two\"\n[particles]\ncount = 100\n[box]\nlx = 5.0\nly = 5.0\n[contact]\nmodel = \"{model}\"\n\
             [base]\namplitude = 0.3\n[[stages]]\nname = \"a\"\ndt_over_tc = 10\nsteps = 300\n[[stages]]\nname = \"b\"\n\
             dt_over_tc = 20\nsteps = 600\n[output]\nenergy_every = 30\ndump_every = 30\n"
        )
    };
    std::fs::write(&scenario, text("lsd")).unwrap();
    let builtin = dir.join("builtin");
    let o = dem().args(["run", "--quiet"]).arg(&scenario).arg("--out").arg(&builtin).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let mut registry = dem_scenario::registry::Registry::builtin();
    registry.register::<LsdCopy>();
    let copy_file = dir.join("copy.toml");
    std::fs::write(&copy_file, text("lsd-copy")).unwrap();
    let (s, source) = dem_scenario::load_scenario_with(&registry, Some(&copy_file), None, &[]).unwrap();
    let copy = dir.join("copy");
    let fresh = dem_scenario::driver::Fresh { out: copy.clone(), ..Default::default() };
    let summary =
        dem_scenario::driver::run_fresh(&registry, &s, &source, &fresh, &mut dem_scenario::progress::Quiet, None)
            .unwrap();
    assert_eq!(summary.status, "completed");

    let analyse = |run: &Path| {
        let o = dem().args(["analyze", "--quiet"]).arg(run).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        run.join("analysis")
    };
    let (a, b) = (analyse(&builtin), analyse(&copy));
    let (x, y) = (std::fs::read(a.join("frames.csv")).unwrap(), std::fs::read(b.join("frames.csv")).unwrap());
    assert!(x == y, "frames.csv differs between the built-in law's analysis and the copy's");
    // The profiles too, but for the stresses: without the law's linear stiffness they are
    // kinetic only (the analysis says so).
    let ((ha, ra), (hb, rb)) = (parse_csv(&a.join("profiles.csv")), parse_csv(&b.join("profiles.csv")));
    assert_eq!(ha, hb);
    assert!(!ra.is_empty() && ra.len() == rb.len());
    let stress = |name: &str| name.starts_with("sigma") || name.starts_with("p") && name != "phi" && name != "phi_err";
    for (k, name) in ha.iter().enumerate().filter(|(_, n)| !stress(n)) {
        for (row_a, row_b) in ra.iter().zip(&rb) {
            assert_eq!(row_a[k], row_b[k], "profiles.csv column {name}");
        }
    }
    let notes = std::fs::read_to_string(b.join("summary.json")).unwrap();
    assert!(
        notes.contains("contact.model = \\\"lsd-copy\\\" is not registered")
            && notes.contains("time steps are read from the run's summary.json")
            && notes.contains("no contact part in the stress"),
        "{notes}"
    );
    // Without summary.json the time steps are unknown: refused, saying so.
    std::fs::remove_file(copy.join("summary.json")).unwrap();
    let o = dem().args(["analyze", "--quiet"]).arg(&copy).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("without the run's summary.json"), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}
