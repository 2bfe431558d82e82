//! Fuzzing of the scenario parser, the `--set` overrides, the validator, the resource limits
//! and the engine builder: mutated scenario files never panic; each is accepted (and then
//! builds or is refused with an error) or refused with an error that names its source.
//!
//! Memory stays bounded: in this process a scenario is built only when its resource estimate
//! ([`dem_cli::limits::estimate`], which validation checks against `[limits]`) is small, and the
//! built engine's planned steps are checked against the estimate's; a share of the cases also
//! run `dem run --stop-after 0` (build, outputs, checkpoints) as a child under `ulimit -v`, so
//! that an allocation the estimate misses fails the test instead of the machine. The `[limits]`
//! keys are fuzzed like the others.
//!
//! The case count is 2000 by default (a few seconds); set `DEM_FUZZ_CASES` for longer runs, e.g.
//! `DEM_FUZZ_CASES=200000 cargo test --release -p dem-cli --test fuzz_scenario`.

use dem_cli::limits::estimate;
use dem_cli::scenario::{DEFAULT_PRESET, PAPER_PRESET, parse_scenario};
use dem_cli::validate::validate;
use proptest::prelude::*;

mod support;

/// Largest estimate (bytes) of a scenario built in this process.
const IN_PROCESS_BYTES: f64 = 256e6;

/// `limits.memory_gb` of the child runs, and their virtual-memory cap (KiB): three times the
/// limit, room for the estimate's error, thread stacks and the allocator's reservations.
const CHILD_MEMORY_GB: f64 = 0.5;
const CHILD_CAP_KIB: u64 = 1_500_000;

const SOURCE: &str = "fuzz.toml";

/// Values that probe the edges of every type and range.
const TOKENS: &[&str] = &[
    "-1",
    "0",
    "0.0",
    "-0.0",
    "1",
    "2",
    "1e308",
    "1e-308",
    "5e-324",
    "nan",
    "inf",
    "-inf",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "\"\"",
    "\"x\"",
    "\"lsd\"",
    "\"hertz-mindlin\"",
    "\"lammps-classic\"",
    "[]",
    "[1, 2]",
    "{}",
    "{ a = 1 }",
    "true",
    "false",
    "1979-05-27",
    "0.3",
    "1000.0",
    "1e8",
    "0.95",
    "6400",
    "40.0",
    "1e30",
    "1e10",
    "1e15",
    "1e16",
    "0.001",
    "64",
];

/// One edit of a scenario text.
#[derive(Clone, Debug)]
enum Mutation {
    /// Replace the value of line `line` (modulo the line count) by a token.
    Value { line: usize, token: usize },
    /// Replace it by an arbitrary number.
    Number { line: usize, value: f64 },
    /// Delete a line.
    Delete { line: usize },
    /// Duplicate a line.
    Duplicate { line: usize },
    /// Insert a `key = value` line with a random key.
    Insert { line: usize, key: String, token: usize },
    /// Insert arbitrary characters at a byte offset (rounded to a char boundary).
    Garbage { at: usize, text: String },
    /// Cut the text at a byte offset.
    Truncate { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let line = 0usize..200;
    let token = 0..TOKENS.len();
    prop_oneof![
        4 => (line.clone(), token.clone()).prop_map(|(line, token)| Mutation::Value { line, token }),
        2 => (line.clone(), any::<f64>()).prop_map(|(line, value)| Mutation::Number { line, value }),
        1 => line.clone().prop_map(|line| Mutation::Delete { line }),
        1 => line.clone().prop_map(|line| Mutation::Duplicate { line }),
        1 => (line.clone(), "[a-z_]{1,12}", token).prop_map(|(line, key, token)| Mutation::Insert { line, key, token }),
        1 => (0usize..4000, "\\PC{0,6}").prop_map(|(at, text)| Mutation::Garbage { at, text }),
        1 => (0usize..4000).prop_map(|at| Mutation::Truncate { at }),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len().max(1);
    match m {
        Mutation::Value { line, token } => set_value(&mut lines, line % n, TOKENS[*token]),
        Mutation::Number { line, value } => set_value(&mut lines, line % n, &format!("{value:?}")),
        Mutation::Delete { line } => {
            if !lines.is_empty() {
                lines.remove(line % n);
            }
        }
        Mutation::Duplicate { line } => {
            if let Some(l) = lines.get(line % n).cloned() {
                lines.insert(line % n, l);
            }
        }
        Mutation::Insert { line, key, token } => lines.insert(line % n, format!("{key} = {}", TOKENS[*token])),
        Mutation::Garbage { at, text: garbage } => {
            let mut s = lines.join("\n");
            let mut at = (*at).min(s.len());
            while !s.is_char_boundary(at) {
                at -= 1;
            }
            s.insert_str(at, garbage);
            return s;
        }
        Mutation::Truncate { at } => {
            let s = lines.join("\n");
            let mut at = (*at).min(s.len());
            while !s.is_char_boundary(at) {
                at -= 1;
            }
            return s[..at].to_string();
        }
    }
    lines.join("\n")
}

fn set_value(lines: &mut [String], line: usize, value: &str) {
    if let Some(l) = lines.get_mut(line)
        && let Some(eq) = l.find('=')
    {
        *l = format!("{} {value}", &l[..=eq]);
    }
}

/// Parses, resolves, validates and (for beds small enough to place quickly) builds.
fn exercise(text: &str, overrides: &[String]) {
    let mut scenario = match parse_scenario(text, SOURCE, overrides) {
        Ok(s) => s,
        Err(e) => {
            let message = e.to_string();
            assert!(message.contains(SOURCE) || message.contains("--set"), "error without its source: {message}");
            return;
        }
    };
    scenario.resolve();
    if let Err(e) = validate(&scenario, SOURCE) {
        assert!(e.to_string().contains(SOURCE), "error without its source: {e}");
        return;
    }
    // An accepted scenario is within its limits.
    let e = estimate(&scenario);
    let limits = &scenario.limits;
    assert!(e.total_bytes() <= limits.memory_gb * 1e9, "accepted above its memory limit: {e}");
    assert!(e.planned_steps().is_none_or(|n| n <= limits.total_steps), "accepted above its step limit: {e}");
    if scenario.particles.count > 3000 || e.total_bytes() > IN_PROCESS_BYTES {
        return;
    }
    // Building places the particles and may still refuse (for example a bed that does not fit
    // under the lid); it must not panic. What it builds plans the steps the estimate counted.
    let planned = dem_cli::registry::Registry::builtin()
        .build_stages(&scenario, SOURCE)
        .map(|(_, stages)| stages.iter().map(|s| s.max_steps as f64).sum::<f64>());
    if let Ok(planned) = planned {
        assert_eq!(Some(planned), e.planned_steps(), "the built stages plan other steps than the estimate: {e}");
    }
}

/// Runs `dem run` on `text` as a child with `--set limits.memory_gb=`[`CHILD_MEMORY_GB`], then
/// `sets`, under `ulimit -v` [`CHILD_CAP_KIB`], stopping at step 0 (it builds the engine and
/// writes the outputs and checkpoints): it exits 0 or 1 with an error message, never by a
/// signal, an allocation failure or a panic, within 60 s.
fn run_capped(text: &str, sets: &[String], case: u64) {
    let dir = std::env::temp_dir().join(format!("dem-fuzz-{}-{case}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("fuzz.toml");
    std::fs::write(&file, text).unwrap();
    let memory = format!("limits.memory_gb={CHILD_MEMORY_GB}");
    let mut args: Vec<&std::ffi::OsStr> = vec!["run".as_ref(), file.as_ref()];
    args.extend(["--quiet", "--stop-after", "0", "--set", &memory, "--out"].map(std::ffi::OsStr::new));
    let out = dir.join("out");
    args.push(out.as_ref());
    args.extend(sets.iter().flat_map(|set| ["--set", set.as_str()]).map(std::ffi::OsStr::new));
    let o = support::dem_capped(args, &dir, CHILD_CAP_KIB, std::time::Duration::from_secs(60));
    let _ = std::fs::remove_dir_all(&dir);
    let (code, stderr) = (o.code, &o.stderr);
    assert!(
        matches!(code, Some(0 | 1)) && !stderr.contains("panicked") && !stderr.contains("memory allocation"),
        "{o} under ulimit -v {CHILD_CAP_KIB}: {stderr}\n--- sets {sets:?}, scenario:\n{text}"
    );
}

fn cases() -> u32 {
    std::env::var("DEM_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(2000)
}

/// The presets at a size the builder places quickly, so that mutations reach the builder, with
/// a `[limits]` section for the mutations to reach.
fn small(preset: &str) -> String {
    let text = preset.replace("count = 6400", "count = 400").replace("count = 1600", "count = 400");
    format!("{text}\n[limits]\nmemory_gb = 8.0\ntotal_steps = 1e10\n")
}

/// Child runs: a share of the cases, at least 16.
fn child_cases() -> u32 {
    (cases() / 40).max(16)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenarios_never_panic(
        paper in any::<bool>(),
        mutations in proptest::collection::vec(mutation(), 1..6),
    ) {
        let mut text = small(if paper { PAPER_PRESET } else { DEFAULT_PRESET });
        for m in &mutations {
            text = apply(&text, m);
        }
        exercise(&text, &[]);
    }

    #[test]
    fn random_overrides_never_panic(
        key in prop_oneof![
            Just("contact.mu".to_string()),
            Just("stages.0.steps".to_string()),
            Just("stages.9.cycles".to_string()),
            Just("base".to_string()),
            Just("particles.count".to_string()),
            Just("lid.height.x".to_string()),
            Just("limits.memory_gb".to_string()),
            Just("limits.total_steps".to_string()),
            Just("limits".to_string()),
            Just("box.lx".to_string()),
            Just("analysis.phase_bins".to_string()),
            Just("".to_string()),
            "[a-z_.0-9]{0,20}",
        ],
        token in 0..TOKENS.len(),
        raw in "\\PC{0,8}",
        use_raw in any::<bool>(),
    ) {
        let value = if use_raw { raw } else { TOKENS[token].to_string() };
        exercise(&small(DEFAULT_PRESET), &[format!("{key}={value}")]);
        exercise(&small(DEFAULT_PRESET), std::slice::from_ref(&key));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: child_cases(), failure_persistence: None, ..ProptestConfig::default() })]

    /// Mutated scenarios run as children under a memory cap: building and starting a run stays
    /// within it (the estimate refused what would not).
    #[test]
    fn mutated_scenarios_run_within_a_memory_cap(
        paper in any::<bool>(),
        mutations in proptest::collection::vec(mutation(), 1..4),
        case in any::<u64>(),
    ) {
        let mut text = small(if paper { PAPER_PRESET } else { DEFAULT_PRESET });
        for m in &mutations {
            text = apply(&text, m);
        }
        run_capped(&text, &[], case);
    }

    /// The `[limits]` keys and the sizes they bound, set to edge values (with `--set`), in this
    /// process and as children under the memory cap.
    #[test]
    fn limits_and_sizes_run_within_a_memory_cap(
        key in prop_oneof![
            Just("limits.memory_gb"),
            Just("limits.total_steps"),
            Just("box.lx"),
            Just("particles.count"),
            Just("analysis.phase_bins"),
            Just("analysis.profile_height"),
            Just("stages.0.dt_over_tc"),
            Just("stages.0.cycles"),
            Just("base.amplitude"),
        ],
        token in 0..TOKENS.len(),
        case in any::<u64>(),
    ) {
        let text = small(DEFAULT_PRESET);
        let sets = [format!("{key}={}", TOKENS[token])];
        run_capped(&text, &sets, case);
        exercise(&text, &sets);
    }
}
