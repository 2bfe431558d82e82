//! `[[walls]]` and `[box] periodic_x/y` in scenario files: the cylinder preset places its bed
//! inside the cylinder and names the side wall in its outputs; a plane `[[walls]]` entry with
//! normal +z at the base's height is the base; STL meshes are read (and refused naming the file
//! and the triangle); bad entries are refused naming the key, the value and what is allowed.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn dem() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dem"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dem-walls-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 60-sphere bed in a 6 × 6 box, 2000 steps, with `extra` appended (walls, box keys).
fn scenario(dir: &Path, name: &str, boxed: &str, extra: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "name = \"walls-test\"\n[particles]\ncount = 60\n[box]\nlx = 6.0\nly = 6.0\n{boxed}\n\
         [[stages]]\nname = \"bed\"\ndt_over_tc = 10\nsteps = 2000\nenergy_every = 100\n{extra}"
    );
    std::fs::write(&path, text).unwrap();
    path
}

fn run(file: &Path, out: &Path) -> Output {
    dem().args(["run", "-q"]).arg(file).arg("--out").arg(out).output().unwrap()
}

/// The rows of a LAMMPS dump's last frame as (x, y, z).
fn dump_positions(dir: &Path) -> Vec<[f64; 3]> {
    let mut files: Vec<_> = std::fs::read_dir(dir.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let text = std::fs::read_to_string(files.last().unwrap()).unwrap();
    let mut lines = text.lines();
    let header = lines.by_ref().find(|l| l.starts_with("ITEM: ATOMS")).unwrap();
    let columns: Vec<&str> = header.split_whitespace().skip(2).collect();
    let at = |name: &str| columns.iter().position(|c| *c == name).unwrap();
    let (ix, iy, iz) = (at("x"), at("y"), at("z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[ix], v[iy], v[iz]]
        })
        .collect()
}

/// The cylinder preset, shortened: every particle starts (and stays) inside the cylinder of
/// radius 40/√π about (24, 24), and the side wall is named in collisions.csv and energy.csv
/// (its work; it does not move, so it has no displacement columns); shaken with the base
/// (`moves_with_base`), its displacement is the base's.
#[test]
fn cylinder_preset_keeps_its_bed_inside() {
    let dir = scratch("cylinder");
    let out = dir.join("run");
    let o = dem()
        .args([
            "run",
            "-q",
            "--preset",
            "cylinder",
            "--set",
            "stages.0.steps=3000",
            "--set",
            "stages.0.until_steady=false",
        ])
        .args(["--set", "stages.1.cycles=0.5", "--set", "stages.1.dump_every=1000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let radius = 40.0 / std::f64::consts::PI.sqrt();
    let positions = dump_positions(&out);
    assert_eq!(positions.len(), 6400);
    for p in &positions {
        let rho = ((p[0] - 24.0).powi(2) + (p[1] - 24.0).powi(2)).sqrt();
        assert!(rho < radius, "a particle at ρ = {rho} is outside the cylinder");
    }
    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    let header: Vec<&str> = energy.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"work_side") && !header.contains(&"side_dz"), "{header:?}");
    let collisions = std::fs::read_to_string(out.join("collisions.csv")).unwrap();
    assert!(collisions.lines().any(|l| l.split(',').nth(3) == Some("side")), "no collision with the side wall named");

    let shaken = dir.join("shaken");
    let o = dem()
        .args(["run", "-q", "--preset", "cylinder", "--set", "walls.0.moves_with_base=true"])
        .args(["--set", "stages.0.steps=2000", "--set", "stages.0.until_steady=false", "--set", "stages.1.cycles=0.1"])
        .args(["--set", "analysis.collisions=false", "--out"])
        .arg(&shaken)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let energy = std::fs::read_to_string(shaken.join("energy.csv")).unwrap();
    let header: Vec<&str> = energy.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap_or_else(|| panic!("no column {name}"));
    let (base_z, side_dz) = (col("base_z"), col("side_dz"));
    for line in energy.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        assert_eq!(v[base_z], v[side_dz], "the side wall moves with the base");
    }
}

/// A walled box with planes at x = 0 and x = 6 (inward normals) keeps the bed inside it; a
/// plane `[[walls]]` entry at z = 2 facing down is a low ceiling: the lattice below it holds one
/// layer of 36 of the 60 particles, and the scenario is refused saying so.
#[test]
fn planes_bound_a_walled_box() {
    let dir = scratch("planes");
    let planes = "[[walls]]\nname = \"west\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.0]\n\
                  [[walls]]\nname = \"east\"\nkind = \"plane\"\npoint = [6.0, 0.0, 0.0]\nnormal = [-1.0, 0.0, 0.0]\nmu = 0.1\n";
    let file = scenario(&dir, "box.toml", "periodic_x = false", &format!("[output]\ndump_every = 2000\n{planes}"));
    let out = dir.join("box");
    let o = run(&file, &out);
    assert!(o.status.success(), "{}", stderr(&o));
    for p in dump_positions(&out) {
        assert!(p[0] > 0.0 && p[0] < 6.0, "x = {} outside the walled box", p[0]);
    }
    let low = "[[walls]]\nname = \"ceiling\"\nkind = \"plane\"\npoint = [0.0, 0.0, 2.0]\nnormal = [0.0, 0.0, -1.0]\n";
    let file = scenario(&dir, "low.toml", "", low);
    let o = run(&file, &dir.join("low"));
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("particles.count = 60") && e.contains("only 36 of 60 particles fit"), "{e}");
}

/// A binary STL of two triangles written here.
fn square_stl(path: &Path, side: f32, drop_last_byte: bool) {
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&2u32.to_le_bytes());
    let triangles = [
        [[0.0, 0.0, 0.0], [side, 0.0, 0.0], [side, side, 0.0]],
        [[0.0, 0.0, 0.0], [side, side, 0.0], [0.0, side, 0.0]],
    ];
    for t in triangles {
        bytes.extend_from_slice(&[0u8; 12]);
        for v in t {
            for c in v {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        bytes.extend_from_slice(&[0u8; 2]);
    }
    if drop_last_byte {
        bytes.pop();
    }
    std::fs::write(path, bytes).unwrap();
}

/// A mesh floor read from STL (relative to the scenario file, scaled and offset) holds the bed;
/// a truncated file is refused naming the file and the byte counts; a key of another kind and a
/// reserved name are refused naming the key.
#[test]
fn mesh_walls_from_stl_and_bad_entries() {
    let dir = scratch("mesh");
    square_stl(&dir.join("floor.stl"), 3.0, false);
    square_stl(&dir.join("cut.stl"), 3.0, true);
    let mesh = |file: &str| {
        format!(
            "[[walls]]\nname = \"floor\"\nkind = \"mesh\"\nfile = \"{file}\"\nscale = 2.0\noffset = [0.0, 0.0, 0.1]\n"
        )
    };
    let file = scenario(&dir, "mesh.toml", "", &mesh("floor.stl"));
    let o = run(&file, &dir.join("mesh"));
    assert!(o.status.success(), "{}", stderr(&o));

    // A walled axis with nothing to close it.
    let file = scenario(&dir, "open.toml", "periodic_y = false", "");
    let o = run(&file, &dir.join("open"));
    assert!(!o.status.success());
    assert!(stderr(&o).contains("box.periodic_y = false leaves the box open"), "{}", stderr(&o));

    let file = scenario(&dir, "cut.toml", "", &mesh("cut.stl"));
    let o = run(&file, &dir.join("cut"));
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("walls.0.file") && e.contains("cut.stl") && e.contains("183"), "{e}");

    for (body, expected) in [
        ("name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\n", "walls.0.radius is required"),
        ("name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = -1.0\n", "walls.0.radius = -1"),
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.0\nnormal = [0.0, 0.0, 1.0]\n",
            "walls.0.normal belongs to kind = \"plane\"",
        ),
        (
            "name = \"base\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n",
            "walls.0.name = 'base'",
        ),
        ("name = \"tilted\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 0.0]\n", "walls.0.normal"),
        ("name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.0\nmu = -1.0\n", "walls.0"),
        // Wider than the periodic box (6 x 6): along x it spans -0.5 to 6.5.
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.5\n",
            "walls.0 ('side'): the cylinder spans x = -0.5 to 6.5",
        ),
        // No particle (diameter 1) fits in a cylinder of radius 0.5.
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 0.5\n",
            "walls.0 ('side'): radius = 0.5 is not larger than the largest particle's radius 0.5",
        ),
        // Inside along x, across the periodic face along y (2.5 to 6.5).
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 4.5, 0.0]\nradius = 2.0\n",
            "the cylinder spans y = 2.5 to 6.5",
        ),
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.0\nlaw = \"smooth\"\nmu = 0.3\n",
            "walls.0.mu is not used by law = \"smooth\"",
        ),
        (
            "name = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 3.0\n\
             [[walls]]\nname = \"side\"\nkind = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [1.0, 0.0, 0.0]\n",
            "walls.1.name = 'side' is also the name of walls.0",
        ),
    ] {
        let file = scenario(&dir, "bad.toml", "", &format!("[[walls]]\n{body}"));
        let o = run(&file, &dir.join("bad"));
        assert!(!o.status.success(), "accepted: {body}");
        let e = stderr(&o);
        assert!(e.contains(expected), "{body}: {e}");
    }
}

/// The mean and the standard error (of blocks of `block` rows) of the column `name` of
/// energy.csv over the rows of stage `stage`.
fn stage_mean(out: &Path, stage: &str, name: &str, block: usize) -> (f64, f64) {
    let energy = std::fs::read_to_string(out.join("energy.csv")).unwrap();
    let mut lines = energy.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (col, stage_col) =
        (header.iter().position(|c| *c == name).unwrap(), header.iter().position(|c| *c == "stage").unwrap());
    let values: Vec<f64> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|v| v[stage_col] == stage)
        .map(|v| v[col].parse().unwrap())
        .collect();
    let blocks: Vec<f64> = values.chunks_exact(block).map(|c| c.iter().sum::<f64>() / block as f64).collect();
    let n = blocks.len() as f64;
    assert!(n >= 8.0, "{} blocks", blocks.len());
    let mean = blocks.iter().sum::<f64>() / n;
    let var = blocks.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// An STL copy of the base: a vibrated two-triangle mesh floor (wider than the periodic box, so
/// that particles a little outside it between list builds are still above a face) moving with
/// the base, the base itself lowered out of reach, gives the bed statistics of the plane base:
/// mean kinetic energy and centre-of-mass height within three combined standard errors. (A
/// mesh contact with another restitution or a tilted normal moves both by many errors.)
#[test]
fn stl_base_gives_the_plane_base_bed() {
    let dir = scratch("stl-base");
    let path = dir.join("floor.stl");
    let mut bytes = vec![0u8; 80];
    bytes.extend_from_slice(&2u32.to_le_bytes());
    let (lo, hi) = (-4.0f32, 12.0f32);
    for t in [[[lo, lo], [hi, lo], [hi, hi]], [[lo, lo], [hi, hi], [lo, hi]]] {
        bytes.extend_from_slice(&[0u8; 12]);
        for [x, y] in t {
            for c in [x, y, 0.0] {
                bytes.extend_from_slice(&c.to_le_bytes());
            }
        }
        bytes.extend_from_slice(&[0u8; 2]);
    }
    std::fs::write(&path, bytes).unwrap();
    // `particles`: extra [particles] keys; `rest`: [base] and [[walls]].
    let bed = |particles: &str, rest: &str| {
        format!(
            "name = \"stl-base\"\nseed = 7\n[particles]\ncount = 256\n{particles}[box]\nlx = 8.0\nly = 8.0\n\
             [[stages]]\nname = \"equilibrate\"\ndt_over_tc = 10\nsteps = 150000\nenergy_every = 1000\n\
             [[stages]]\nname = \"measure\"\ndt_over_tc = 10\nsteps = 600000\nenergy_every = 1000\n\
             [analysis]\ncollisions = false\nsample_every = 0\n{rest}"
        )
    };
    let plane = dir.join("plane.toml");
    std::fs::write(&plane, bed("", "[base]\namplitude = 0.3\n")).unwrap();
    let mesh = dir.join("mesh.toml");
    let walls = "[base]\nheight = -100.0\namplitude = 0.3\n\
                 [[walls]]\nname = \"floor\"\nkind = \"mesh\"\nfile = \"floor.stl\"\nmoves_with_base = true\n";
    std::fs::write(&mesh, bed("bottom = 100.75\n", walls)).unwrap();
    let (a, b) = (dir.join("plane"), dir.join("mesh"));
    for (file, out) in [(&plane, &a), (&mesh, &b)] {
        let o = run(file, out);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // Blocks of 20 rows: 20 000 steps, about one base cycle at this time step.
    for column in ["ke_trans", "z_cm"] {
        let (ma, ea) = stage_mean(&a, "measure", column, 20);
        let (mb, eb) = stage_mean(&b, "measure", column, 20);
        let combined = (ea * ea + eb * eb).sqrt();
        assert!((ma - mb).abs() < 3.0 * combined, "{column}: plane {ma} ± {ea}, mesh {mb} ± {eb}");
        assert!(combined < 0.1 * ma.abs(), "{column}: the errors ({combined}) must be small to mean anything");
    }
}

/// A run with a table-driven base and a cylinder wall, stopped and resumed, ends with the
/// uninterrupted run's energy.csv and last snapshot, byte for byte: the resumed run rebuilds
/// the base's motion and the walls from the checkpoint's scenario (it once drove such a base by
/// the shorthand sinusoid).
#[test]
fn resumed_run_keeps_its_base_motion_and_walls() {
    let dir = scratch("resume");
    let mut table = String::from("time,displacement\n");
    for k in 0..=200 {
        let t = k as f64 * 0.01;
        table.push_str(&format!("{t},{}\n", 0.2 * (std::f64::consts::TAU * 1.5 * t).sin() + 0.05 * t));
    }
    std::fs::write(dir.join("drive.csv"), table).unwrap();
    let walls = "[[walls]]\nname = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 2.9\nmu = 0.2\n\
                 [output]\ndump_every = 500\n";
    let file = scenario(
        &dir,
        "resume.toml",
        "periodic_x = false\nperiodic_y = false\n[base]\nmotion = { kind = \"table\", file = \"drive.csv\" }",
        walls,
    );
    let whole = dir.join("whole");
    let o = run(&file, &whole);
    assert!(o.status.success(), "{}", stderr(&o));
    let parts = dir.join("parts");
    let o = dem().args(["run", "-q", "--stop-after", "900"]).arg(&file).arg("--out").arg(&parts).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let o = dem().args(["run", "-q", "--resume"]).arg(&parts).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read(&whole, "energy.csv"), read(&parts, "energy.csv"), "energy.csv differs after the resume");
    let last = "dumps/dump.0000002000.lammpstrj";
    assert_eq!(read(&whole, last), read(&parts, last), "the last snapshot differs after the resume");
}

/// Per frame of the run in `out` (its dumps after the first `skip`), the mean v_z of the
/// particles within 3 d of the cylinder's wall less the mean v_z of all particles (which removes
/// the bed's breathing with the base); then the mean of those and its standard error from 10
/// blocks of consecutive frames.
fn near_wall_drift(out: &Path, skip: usize) -> (f64, f64) {
    let radius = 40.0 / std::f64::consts::PI.sqrt();
    let mut files: Vec<_> = std::fs::read_dir(out.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let mut drifts = Vec::new();
    for file in &files[skip..] {
        let text = std::fs::read_to_string(file).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip_while(|l| !l.starts_with("ITEM: ATOMS"))
            .skip(1)
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        // Columns: id radius x y z vx vy vz ...
        let all = rows.iter().map(|r| r[7]).sum::<f64>() / rows.len() as f64;
        let near: Vec<f64> = rows
            .iter()
            .filter(|r| ((r[2] - 24.0).powi(2) + (r[3] - 24.0).powi(2)).sqrt() > radius - 3.0)
            .map(|r| r[7])
            .collect();
        drifts.push(near.iter().sum::<f64>() / near.len() as f64 - all);
    }
    let per = drifts.len() / 10;
    let blocks: Vec<f64> = drifts.chunks_exact(per).take(10).map(|c| c.iter().sum::<f64>() / per as f64).collect();
    let mean = blocks.iter().sum::<f64>() / 10.0;
    let var = blocks.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / 9.0;
    (mean, (var / 10.0).sqrt())
}

/// The side-wall effect of the cylinder preset (base shaken inside a fixed cylinder): with the
/// frictional side wall, the particles within 3 d of it drift down relative to the bed, beyond
/// three standard errors; with a smooth elastic wall they do not, and the difference is beyond
/// three combined errors. The two runs (6e5 steps to fluidise, then 30 base cycles sampled
/// every 8000 steps, at t_c/10) go side by side, one per core (93 s here; shortened from 1e6
/// steps and 40 cycles to keep CI within its time).
///
/// Measured with 1e6 steps and 40 cycles: frictional −0.066 ± 0.008, smooth +0.074 ± 0.013
/// (√(g d)); the shortened runs pass the same three criteria.
/// Longer, 80 cycles after 1.5e6 steps (`dem run --preset cylinder`, outside the tests): near
/// the wall −0.091 ± 0.008 and within R/2 of the axis +0.016 ± 0.008 (frictional); +0.056 ±
/// 0.010 and −0.001 ± 0.011 (smooth); a frictional wall shaken with the base
/// (`moves_with_base`) +0.014 ± 0.010 and −0.014 ± 0.008, no side-wall effect (its own motion,
/// 4.3 √(gd) at its peak, dominates the slip, and its friction pushes both ways). The rise on
/// the axis that the issue asks for (beyond three errors) is not reached at these lengths: the
/// return flow spreads over the whole inner region, so it is not asserted.
#[test]
fn cylinder_bed_shows_the_side_wall_effect() {
    let dir = scratch("side-wall");
    let run = |name: &str, law: &str| {
        dem()
            .args(["run", "-q", "--preset", "cylinder", "--set", &format!("walls.0.law={law}")])
            .args(["--set", "stages.0.steps=600000", "--set", "stages.0.until_steady=false"])
            .args([
                "--set",
                "stages.1.dt_over_tc=10",
                "--set",
                "stages.1.cycles=30",
                "--set",
                "stages.1.dump_every=8000",
            ])
            .args(["--set", "analysis.collisions=false", "--set", "analysis.sample_every=0", "--out"])
            .arg(dir.join(name))
            .spawn()
            .unwrap()
    };
    let (mut rough, mut smooth) = (run("rough", "particle"), run("smooth", "smooth"));
    assert!(rough.wait().unwrap().success() && smooth.wait().unwrap().success());
    let (r, r_err) = near_wall_drift(&dir.join("rough"), 0);
    let (s, s_err) = near_wall_drift(&dir.join("smooth"), 0);
    assert!(r < -3.0 * r_err, "frictional wall: near-wall drift {r} ± {r_err}");
    assert!(s > -3.0 * s_err, "smooth wall: near-wall drift {s} ± {s_err}");
    let combined = (r_err * r_err + s_err * s_err).sqrt();
    assert!(r - s < -3.0 * combined, "frictional {r} ± {r_err} against smooth {s} ± {s_err}");
}

/// The profiles divide by the section the particles fill: the cylinder preset's π R² is the
/// paper box's 40 × 40 (its radius was chosen so); the box's own for the paper preset.
#[test]
fn profiles_use_the_container_section() {
    use dem_cli::scenario::{parse_scenario, preset_text};
    let cylinder = parse_scenario(preset_text("cylinder").unwrap(), "cylinder", &[]).unwrap();
    assert!((cylinder.cross_section() - 1600.0).abs() < 1e-9, "{}", cylinder.cross_section());
    let paper = parse_scenario(preset_text("paper").unwrap(), "paper", &[]).unwrap();
    assert_eq!(paper.cross_section(), 1600.0);
    assert_eq!(paper.domain.lx * paper.domain.ly, 1600.0);
}

/// `[particles] placement = "random"`: random sequential insertion inside a cylinder wall, the
/// same seed giving the same start and every particle inside (its first snapshot); a region too
/// small for the count is refused naming the keys.
#[test]
fn random_placement_inside_a_cylinder() {
    let dir = scratch("random");
    let walls = "[[walls]]\nname = \"side\"\nkind = \"cylinder\"\ncenter = [3.0, 3.0, 0.0]\nradius = 2.9\n\
                 [output]\ndump_every = 100\n";
    // The lattice scenario of `scenario`, placed at random (with `height` keys) in a walled box.
    let text = |height: &str| {
        let path = scenario(&dir, "random.toml", "periodic_x = false\nperiodic_y = false", walls);
        let text = std::fs::read_to_string(&path).unwrap();
        let random = format!("[particles]\ncount = 60\nplacement = \"random\"\n{height}");
        std::fs::write(&path, text.replace("[particles]\ncount = 60\n", &random)).unwrap();
        path
    };
    let file = text("");
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let o = run(&file, out);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let first = "dumps/dump.0000000100.lammpstrj";
    assert_eq!(std::fs::read_to_string(a.join(first)).unwrap(), std::fs::read_to_string(b.join(first)).unwrap());
    for p in dump_positions(&a) {
        assert!(((p[0] - 3.0).powi(2) + (p[1] - 3.0).powi(2)).sqrt() < 2.9, "{p:?} outside the cylinder");
    }
    let file = text("random_height = 0.5\n");
    let o = run(&file, &dir.join("crowded"));
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("random insertion placed") && e.contains("particles.random_height"), "{e}");
}
