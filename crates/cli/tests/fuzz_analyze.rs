//! Fuzzing of `dem analyze` inputs: dump directories with truncated, repeated, reordered,
//! out-of-box and non-finite frames, garbage bytes, endless lines and bad `energy.csv` rows,
//! with edge values of the options that size the analysis (`--bin-width`, `--epsilon`,
//! `--block-frames`, `--ke-height`, the base). Each case runs the `dem` binary as a child
//! under a 2 GB address-space cap (`ulimit -v`) and a time limit: it must exit with status 0,
//! or 1 with a message on stderr; never a signal (an allocation abort), a panic (101) or a hang.
//!
//! The case count is 200 by default (a few seconds); set `DEM_FUZZ_CASES` for longer runs, e.g.
//! `DEM_FUZZ_CASES=2000 cargo test --release -p dem-cli --test fuzz_analyze`.

mod support;

use proptest::prelude::*;
use std::path::PathBuf;
use std::time::Duration;

/// Address-space cap of each child (KiB).
const MEMORY_KIB: u64 = 2_000_000;

/// Wall-clock limit of each child.
const CHILD_LIMIT: Duration = Duration::from_secs(60);

fn cases() -> u32 {
    std::env::var("DEM_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

/// Exit 0, or 1 with a message.
fn check_outcome(args: &[String], outcome: &support::Capped) -> Result<(), String> {
    let stderr = &outcome.stderr;
    match outcome.code {
        Some(0) => Ok(()),
        Some(1) if !stderr.trim().is_empty() && !stderr.contains("panicked") => Ok(()),
        _ => Err(format!("dem {}: {outcome}, stderr: {stderr}", args.join(" "))),
    }
}

/// A small deterministic generator (SplitMix64) for the base dumps.
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

const L: f64 = 6.0;

/// One frame in our own format (with a radius column) of `n` spheres at time step `step`.
fn frame(step: u64, n: usize, t: f64, mix: &mut Mix) -> String {
    let mut s = format!(
        "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp ff\n0 {L}\n0 {L}\n-0.3 30\n\
         ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz\n"
    );
    for k in 0..n {
        let (i, j, l) = (k % 5, (k / 5) % 5, k / 25);
        let v = [mix.unit() - 0.5, mix.unit() - 0.5, 2.0 * (mix.unit() - 0.5)];
        let x = ((i as f64 * 1.15 + 0.6 + v[0] * t).rem_euclid(L), (j as f64 * 1.15 + 0.6 + v[1] * t).rem_euclid(L));
        let z = 0.55 + l as f64 * 1.1 + (v[2] * t).abs();
        let w = [mix.unit() - 0.5, mix.unit() - 0.5, mix.unit() - 0.5];
        s.push_str(&format!("{k} 0.5 {} {} {z} {} {} {} {} {} {}\n", x.0, x.1, v[0], v[1], v[2], w[0], w[1], w[2]));
    }
    s
}

/// The base run directory: dump files (`files` of them, the frames split between them in
/// time order) and, optionally, an `energy.csv` with a row per frame.
struct Input {
    files: Vec<(String, Vec<u8>)>,
    energy: Option<Vec<u8>>,
}

fn base_input(seed: u64, atoms: usize, frames: usize, files: usize, energy: bool) -> Input {
    let mut mix = Mix(seed);
    let mut out: Vec<(String, Vec<u8>)> = (0..files).map(|f| (format!("dump.{f:04}.lammpstrj"), Vec::new())).collect();
    for k in 0..frames {
        let f = (k * files / frames).min(files - 1);
        out[f].1.extend(frame(100 * k as u64, atoms, k as f64 * 0.01, &mut mix).into_bytes());
    }
    let energy = energy.then(|| {
        let mut s = String::from(
            "step,time,base_z,ke_trans,ke_rot,ke_trans_fluct,ke_rot_fluct,contacts,z_cm,wall_contacts,stage\n",
        );
        for k in 0..frames.max(20) {
            s.push_str(&format!("{},{},0,{},0,0,0,0,1,0,s\n", 100 * k, k as f64 * 0.1, 0.5 + 0.01 * mix.unit()));
        }
        s.into_bytes()
    });
    Input { files: out.into_iter().filter(|(_, b)| !b.is_empty()).collect(), energy }
}

/// Edge words that replace a word of a dump or energy.csv line.
const WORDS: &[&str] = &[
    "1e300",
    "-1e300",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e-320",
    "0",
    "-0",
    "-1",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999",
    "1e6",
    "abc",
    "",
    "0x10",
    "1,2",
    "ITEM: TIMESTEP",
    "ITEM: ATOMS",
];

/// One edit of the input.
#[derive(Clone, Debug)]
enum Mutation {
    /// Cut a dump file at a byte offset.
    Truncate { file: usize, at: usize },
    /// Write a frame of a file again right after itself (a repeated time step).
    RepeatFrame { file: usize, frame: usize },
    /// Swap two frames of a file (time going back).
    SwapFrames { file: usize, a: usize, b: usize },
    /// Copy a dump file under another name (every frame repeated, or files overlapping).
    CopyFile { file: usize },
    /// Replace a word of a line of a dump file.
    Word { file: usize, line: usize, word: usize, token: usize },
    /// Replace a word of a line of energy.csv.
    EnergyWord { line: usize, word: usize, token: usize },
    /// Insert bytes (any, not only UTF-8) at an offset of a dump file.
    Garbage { file: usize, at: usize, bytes: Vec<u8> },
    /// Insert a line longer than the reader's limit.
    LongLine { file: usize, at: usize },
    /// Empty a dump file.
    Empty { file: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let f = 0usize..8;
    prop_oneof![
        2 => (f.clone(), 0usize..20_000).prop_map(|(file, at)| Mutation::Truncate { file, at }),
        2 => (f.clone(), 0usize..8).prop_map(|(file, frame)| Mutation::RepeatFrame { file, frame }),
        1 => (f.clone(), 0usize..8, 0usize..8).prop_map(|(file, a, b)| Mutation::SwapFrames { file, a, b }),
        1 => f.clone().prop_map(|file| Mutation::CopyFile { file }),
        6 => (f.clone(), 0usize..400, 0usize..12, 0..WORDS.len())
            .prop_map(|(file, line, word, token)| Mutation::Word { file, line, word, token }),
        2 => (0usize..30, 0usize..12, 0..WORDS.len()).prop_map(|(line, word, token)| Mutation::EnergyWord { line, word, token }),
        2 => (f.clone(), 0usize..20_000, proptest::collection::vec(any::<u8>(), 1..40))
            .prop_map(|(file, at, bytes)| Mutation::Garbage { file, at, bytes }),
        1 => (f.clone(), 0usize..20_000).prop_map(|(file, at)| Mutation::LongLine { file, at }),
        1 => f.prop_map(|file| Mutation::Empty { file }),
    ]
}

/// Byte offsets of the frames (`ITEM: TIMESTEP` lines) of a dump.
fn frame_starts(bytes: &[u8]) -> Vec<usize> {
    let needle = b"ITEM: TIMESTEP";
    (0..bytes.len().saturating_sub(needle.len() - 1))
        .filter(|&k| bytes[k..].starts_with(needle) && (k == 0 || bytes[k - 1] == b'\n'))
        .collect()
}

fn frame_range(bytes: &[u8], k: usize) -> Option<std::ops::Range<usize>> {
    let starts = frame_starts(bytes);
    let s = *starts.get(k % starts.len().max(1))?;
    let e = starts.iter().copied().find(|&x| x > s).unwrap_or(bytes.len());
    Some(s..e)
}

fn replace_word(bytes: &[u8], line: usize, word: usize, token: &str) -> Vec<u8> {
    let text = String::from_utf8_lossy(bytes).into_owned();
    let mut lines: Vec<String> = text.split('\n').map(str::to_string).collect();
    let n = lines.len();
    let l = &mut lines[line % n];
    let mut words: Vec<String> = l.split(' ').map(str::to_string).collect();
    let w = word % words.len();
    words[w] = token.to_string();
    *l = words.join(" ");
    lines.join("\n").into_bytes()
}

fn apply(input: &mut Input, m: &Mutation) {
    let n = input.files.len();
    if n == 0 {
        return;
    }
    match m {
        Mutation::Truncate { file, at } => {
            let b = &mut input.files[file % n].1;
            b.truncate(at % (b.len() + 1));
        }
        Mutation::RepeatFrame { file, frame } => {
            let b = &mut input.files[file % n].1;
            if let Some(r) = frame_range(b, *frame) {
                let copy = b[r.clone()].to_vec();
                b.splice(r.end..r.end, copy);
            }
        }
        Mutation::SwapFrames { file, a, b: other } => {
            let b = &mut input.files[file % n].1;
            let starts = frame_starts(b);
            if starts.len() >= 2 {
                let (i, j) = (a % starts.len(), other % starts.len());
                let (i, j) = (i.min(j), i.max(j));
                if i != j {
                    let ri = frame_range(b, i).unwrap();
                    let rj = frame_range(b, j).unwrap();
                    let mut out = b[..ri.start].to_vec();
                    out.extend_from_slice(&b[rj.clone()]);
                    out.extend_from_slice(&b[ri.end..rj.start]);
                    out.extend_from_slice(&b[ri.clone()]);
                    out.extend_from_slice(&b[rj.end..]);
                    *b = out;
                }
            }
        }
        Mutation::CopyFile { file } => {
            let (name, bytes) = input.files[file % n].clone();
            input.files.push((format!("{name}.copy.lammpstrj"), bytes));
        }
        Mutation::Word { file, line, word, token } => {
            let b = &mut input.files[file % n].1;
            *b = replace_word(b, *line, *word, WORDS[*token]);
        }
        Mutation::EnergyWord { line, word, token } => {
            if let Some(e) = &mut input.energy {
                // Words of a CSV row are its comma-separated fields.
                let text = String::from_utf8_lossy(e).replace(',', " ");
                let edited = replace_word(text.as_bytes(), *line, *word, WORDS[*token]);
                *e = String::from_utf8_lossy(&edited).replace(' ', ",").into_bytes();
            }
        }
        Mutation::Garbage { file, at, bytes } => {
            let b = &mut input.files[file % n].1;
            let at = at % (b.len() + 1);
            b.splice(at..at, bytes.iter().copied());
        }
        Mutation::LongLine { file, at } => {
            let b = &mut input.files[file % n].1;
            let at = at % (b.len() + 1);
            b.splice(at..at, std::iter::repeat_n(b'7', 70_000));
        }
        Mutation::Empty { file } => input.files[file % n].1.clear(),
    }
}

/// Edge values of the options.
const BIN_WIDTHS: &[&str] = &["1", "0.5", "0.05", "1e-3", "1e-9", "5e-324", "0", "-1", "nan", "inf", "1e300"];
const EPSILONS: &[&str] = &["0.01", "1", "1.0000001", "0", "-0.01", "nan", "1e-300", "1e300"];
const BLOCK_FRAMES: &[&str] = &["1", "2", "3", "0", "18446744073709551615", "18446744073709551616", "-1"];
const KE_HEIGHTS: &[&str] = &["1", "3.5", "1e300", "0", "nan", "-5", "5e-324"];
const BASES: &[&[&str]] = &[
    &["--base-amplitude", "0"],
    &["--base-amplitude", "0.3", "--base-frequency", "5", "--dt", "0.001"],
    &["--base-amplitude", "0.3", "--base-frequency", "1e300", "--dt", "1e300"],
    &["--base-amplitude", "1e300", "--base-frequency", "1e-300", "--dt", "1e-3"],
    &["--base-amplitude", "0.3", "--base-frequency", "5"],
    &["--base-amplitude", "1e-320", "--base-frequency", "1e-300", "--dt", "5e-324"],
    &["--base-amplitude", "0", "--diameter", "1e300"],
    &["--base-amplitude", "0", "--diameter", "1e-300"],
];

fn scratch(tag: &str) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dem-fuzz-analyze-{}-{tag}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes the input as a run directory (`dumps/`, `energy.csv`) and runs `dem analyze` on it
/// (or on its first dump file) with `options`.
fn analyze(input: &Input, options: &[String], single_file: bool) -> Result<(), String> {
    let dir = scratch("case");
    let run = dir.join("run");
    std::fs::create_dir_all(run.join("dumps")).unwrap();
    for (name, bytes) in &input.files {
        std::fs::write(run.join("dumps").join(name), bytes).unwrap();
    }
    if let Some(e) = &input.energy {
        std::fs::write(run.join("energy.csv"), e).unwrap();
    }
    let target = match (single_file, input.files.first()) {
        (true, Some((name, _))) => run.join("dumps").join(name),
        _ => run.clone(),
    };
    let mut args = vec!["analyze".to_string(), "--quiet".to_string(), target.display().to_string()];
    args.extend(options.iter().cloned());
    args.push("--out".into());
    args.push(dir.join("out").display().to_string());
    let outcome = support::dem_capped(&args, &dir, MEMORY_KIB, CHILD_LIMIT);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(!outcome.timed_out, "dem {} ran past {} s", args.join(" "), CHILD_LIMIT.as_secs());
    check_outcome(&args, &outcome)
}

fn pick(list: &[&str], k: Option<usize>, flag: &str, out: &mut Vec<String>) {
    if let Some(k) = k {
        out.push(flag.into());
        out.push(list[k % list.len()].into());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_dumps_never_crash(
        seed in any::<u64>(),
        atoms in 1usize..40,
        frames in 1usize..8,
        files in 1usize..4,
        energy in any::<bool>(),
        single_file in proptest::bool::weighted(0.2),
        mutations in proptest::collection::vec(mutation(), 0..4),
        base in 0..BASES.len(),
        bin_width in proptest::option::weighted(0.3, any::<usize>()),
        epsilon in proptest::option::weighted(0.3, any::<usize>()),
        block_frames in proptest::option::weighted(0.3, any::<usize>()),
        ke_height in proptest::option::weighted(0.2, any::<usize>()),
    ) {
        let mut input = base_input(seed, atoms, frames, files, energy);
        for m in &mutations {
            apply(&mut input, m);
        }
        let mut options: Vec<String> = BASES[base].iter().map(|s| s.to_string()).collect();
        pick(BIN_WIDTHS, bin_width, "--bin-width", &mut options);
        pick(EPSILONS, epsilon, "--epsilon", &mut options);
        pick(BLOCK_FRAMES, block_frames, "--block-frames", &mut options);
        pick(KE_HEIGHTS, ke_height, "--ke-height", &mut options);
        let outcome = analyze(&input, &options, single_file);
        prop_assert!(outcome.is_ok(), "{}", outcome.unwrap_err());
    }
}

/// The classes the issue names, one case each, always run: each must end in status 0 or 1.
#[test]
fn named_classes_never_crash() {
    let good = || base_input(7, 30, 6, 2, true);
    let mut cases: Vec<(&str, Input, Vec<String>)> = Vec::new();
    let opts = |s: &[&str]| s.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let base = opts(&["--base-amplitude", "0"]);
    let mut truncated = good();
    apply(&mut truncated, &Mutation::Truncate { file: 0, at: 3000 });
    cases.push(("truncated frame", truncated, base.clone()));
    let mut repeated = good();
    apply(&mut repeated, &Mutation::RepeatFrame { file: 1, frame: 0 });
    cases.push(("repeated frame", repeated, base.clone()));
    let mut copied = good();
    apply(&mut copied, &Mutation::CopyFile { file: 0 });
    cases.push(("repeated file", copied, base.clone()));
    let mut swapped = good();
    apply(&mut swapped, &Mutation::SwapFrames { file: 0, a: 0, b: 2 });
    cases.push(("frames out of order", swapped, base.clone()));
    let mut outside = good();
    apply(&mut outside, &Mutation::Word { file: 0, line: 12, word: 2, token: 0 });
    cases.push(("atom at x = 1e300", outside, base.clone()));
    let mut nan = good();
    apply(&mut nan, &Mutation::Word { file: 0, line: 12, word: 4, token: 2 });
    cases.push(("non-finite z", nan, base.clone()));
    let mut garbage = good();
    apply(&mut garbage, &Mutation::Garbage { file: 0, at: 500, bytes: vec![0xff, 0, 0xfe, b'\n', 0x80] });
    cases.push(("garbage bytes", garbage, base.clone()));
    let mut long = good();
    apply(&mut long, &Mutation::LongLine { file: 1, at: 0 });
    cases.push(("endless line", long, base.clone()));
    let mut energy = good();
    apply(&mut energy, &Mutation::EnergyWord { line: 3, word: 3, token: 14 });
    cases.push(("garbage in energy.csv", energy, base.clone()));
    cases.push(("tiny bin width", good(), opts(&["--base-amplitude", "0", "--bin-width", "1e-9"])));
    cases.push(("huge epsilon", good(), opts(&["--base-amplitude", "0", "--epsilon", "1e300"])));
    cases.push((
        "huge block frames",
        good(),
        opts(&["--base-amplitude", "0", "--block-frames", "18446744073709551615"]),
    ));
    cases.push(("huge ke height", good(), opts(&["--base-amplitude", "0", "--ke-height", "1e300"])));
    let mut failures = Vec::new();
    for (name, input, options) in &cases {
        if let Err(e) = analyze(input, options, false) {
            failures.push(format!("{name}: {e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
