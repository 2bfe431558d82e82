//! Fuzzing of `dem collide` flags (one collision, `sweep`, `convergence`): random and edge
//! values of `--dt-over-tc`, `--speed`, `--psi1`, `--x`, `--impact-angle`, `--velocity`,
//! `--points`, `--x-min`/`--x-max`, `--resolutions` and the model options. Each case runs the
//! `dem` binary as a child under a 2 GB address-space cap (`ulimit -v`) and a time limit: it
//! must exit with status 0, or 1 with a message on stderr; never a signal (an allocation
//! abort), a panic (101) or a hang.
//!
//! The case count is 150 by default (a few seconds); set `DEM_FUZZ_CASES` for longer runs, e.g.
//! `DEM_FUZZ_CASES=3000 cargo test --release -p dem-cli --test fuzz_collide`.

mod support;

use proptest::prelude::*;
use std::path::PathBuf;
use std::time::Duration;

/// Address-space cap of each child (KiB).
const MEMORY_KIB: u64 = 2_000_000;

/// Wall-clock limit of each child.
const CHILD_LIMIT: Duration = Duration::from_secs(30);

fn cases() -> u32 {
    std::env::var("DEM_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(150)
}

/// Runs `dem ARGS` and checks the outcome: exit 0, or 1 with a message.
fn check(args: &[String]) -> Result<(), String> {
    let dir = scratch();
    let outcome = support::dem_capped(args, &dir, MEMORY_KIB, CHILD_LIMIT);
    std::fs::remove_dir_all(&dir).unwrap();
    let line = args.join(" ");
    if outcome.timed_out {
        return Err(format!("dem {line}: ran past {} s", CHILD_LIMIT.as_secs()));
    }
    let stderr = &outcome.stderr;
    match outcome.code {
        Some(0) => Ok(()),
        Some(1) if !stderr.trim().is_empty() && !stderr.contains("panicked") => Ok(()),
        _ => Err(format!("dem {line}: {outcome}, stderr: {}", stderr.chars().take(600).collect::<String>())),
    }
}

fn scratch() -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("dem-fuzz-collide-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Edge values of the numeric flags.
const NUMBERS: &[&str] = &[
    "0", "-0", "-1", "1", "0.5", "5", "4.999", "200", "1e3", "1e5", "1e9", "1e300", "-1e300", "1e-300", "5e-324",
    "inf", "-inf", "nan", "1e-9", "89.999", "90",
];

/// Flags of every form, with values of their own where the numbers above do not fit.
const COMMON: &[(&str, &[&str])] = &[
    ("--model", &["lsd", "hertz-mindlin", "walton", "x"]),
    ("--target", &["sphere", "wall"]),
    ("--kappa", &[]),
    ("--mu", &[]),
    ("--kn", &[]),
    ("--en", &["0.95", "1", "1.5"]),
    ("--damping", &[]),
    ("--beta0", &["-1", "1", "0", "1.1"]),
    ("--young", &["1e5", "1e8"]),
    ("--poisson", &["0.3", "0.5", "-0.999", "0.6"]),
    ("--dt-over-tc", &["5", "50", "200", "2000", "4.999", "1e4"]),
    ("--tangential", &["luding", "lammps-classic"]),
    ("--first-increment", &["full", "overlap-weighted"]),
    ("--gap-fraction", &["0", "0.5", "100", "1e6"]),
    ("--min-phase-fraction", &["0", "0.49", "0.5"]),
    ("--speed", &["0.01", "1", "100"]),
];

/// Flags of one collision.
const SINGLE: &[(&str, &[&str])] = &[
    ("--psi1", &["0.1", "1", "10", "1e6"]),
    ("--x", &["0.1", "1", "10", "1e6"]),
    ("--impact-angle", &["0", "45", "89.999"]),
    ("--velocity", &["0,0,-1", "1,0,-1", "1e300,0,-1", "0,0,1", "nan,0,-1", "1,2", "0,0,-1e-300"]),
    ("--angular-velocity", &["0,0,0", "0,5,0", "1e300,0,0", "x"]),
];

/// Flags of `sweep` and `convergence`.
const SWEEPS: &[(&str, &[&str])] = &[
    ("--x-min", &["0.1", "1", "1e-3"]),
    ("--x-max", &["10", "100", "1e6"]),
    ("--points", &["1", "2", "60", "1000", "0", "1000001", "1000000", "18446744073709551616"]),
];

/// Flags of `sweep` only, and of `convergence` only.
const SWEEP_ONLY: &[(&str, &[&str])] = &[("--compare", &["lsd,walton", "lsd,hertz-mindlin,walton", "x", ""])];
const CONVERGENCE_ONLY: &[(&str, &[&str])] =
    &[("--resolutions", &["20,50", "5", "4.9", "1e4", "1e9", "0", "nan", "100,20", "", "1e5,1e6"]), ("--x-limit", &[])];

/// One flag: which table, which entry, which value (an own value, an edge number, or a
/// random one).
#[derive(Clone, Debug)]
struct FlagChoice {
    table: usize,
    entry: usize,
    value: usize,
    random: Option<f64>,
}

fn flag_choice() -> impl Strategy<Value = FlagChoice> {
    (0usize..4, any::<usize>(), any::<usize>(), proptest::option::weighted(0.1, any::<f64>()))
        .prop_map(|(table, entry, value, random)| FlagChoice { table, entry, value, random })
}

fn render(sub: usize, choices: &[FlagChoice], impact: Option<usize>) -> (Option<&'static str>, Vec<String>) {
    let sub_name = [None, Some("sweep"), Some("convergence")][sub];
    let mut args = vec!["collide".to_string()];
    if let Some(s) = sub_name {
        args.push(s.to_string());
    }
    let tables: Vec<&[(&str, &[&str])]> = match sub_name {
        None => vec![COMMON, SINGLE, COMMON, SINGLE],
        Some("sweep") => vec![COMMON, SWEEPS, SWEEP_ONLY, COMMON],
        _ => vec![COMMON, SWEEPS, CONVERGENCE_ONLY, COMMON],
    };
    let mut used: Vec<&str> = Vec::new();
    for c in choices {
        let table = tables[c.table % tables.len()];
        let (flag, own) = table[c.entry % table.len()];
        if used.contains(&flag) {
            continue;
        }
        used.push(flag);
        let value = match c.random {
            Some(v) => format!("{v:e}"),
            None => {
                let k = c.value % (own.len() + NUMBERS.len());
                if k < own.len() { own[k].to_string() } else { NUMBERS[k - own.len()].to_string() }
            }
        };
        args.push(flag.to_string());
        args.push(value);
    }
    // One collision needs its impact.
    if sub_name.is_none()
        && let Some(k) = impact
        && !used.iter().any(|f| SINGLE.iter().take(4).any(|(s, _)| s == f))
    {
        args.push(["--psi1", "--x", "--impact-angle", "--psi1"][k % 4].to_string());
        args.push(["1", "2.5", "30", "0.3"][k % 4].to_string());
    }
    if sub_name.is_some() {
        args.push("--out".into());
        args.push(if sub_name == Some("sweep") { "sweep.csv".into() } else { "conv".into() });
    }
    (sub_name, args)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn collide_flags_never_crash(
        sub in prop_oneof![3 => Just(0usize), 1 => Just(1usize), 1 => Just(2usize)],
        choices in proptest::collection::vec(flag_choice(), 0..6),
        impact in proptest::option::weighted(0.9, any::<usize>()),
    ) {
        let (_, args) = render(sub, &choices, impact);
        let outcome = check(&args);
        prop_assert!(outcome.is_ok(), "{}", outcome.unwrap_err());
    }
}

/// Edge values the issue names, one case each, always run: each must end in status 0 or 1.
#[test]
fn named_edges_never_crash() {
    let cases: &[&[&str]] = &[
        &["collide", "--psi1", "1", "--dt-over-tc", "4.999"],
        &["collide", "--psi1", "1", "--dt-over-tc", "nan"],
        &["collide", "--psi1", "1", "--dt-over-tc", "1e5"],
        &["collide", "--psi1", "1", "--speed", "1e300"],
        &["collide", "--psi1", "1", "--speed", "1e-300"],
        &["collide", "--psi1", "1e300"],
        &["collide", "--x", "5e-324"],
        &["collide", "--impact-angle", "90"],
        &["collide", "--velocity", "1e300,0,-1e300"],
        &["collide", "--psi1", "1", "--gap-fraction", "1e300"],
        &["collide", "sweep", "--points", "0", "--out", "s.csv"],
        &["collide", "sweep", "--points", "1000001", "--out", "s.csv"],
        &["collide", "sweep", "--x-min", "1e-300", "--x-max", "1e300", "--points", "20", "--out", "s.csv"],
        &["collide", "sweep", "--x-min", "10", "--x-max", "1", "--out", "s.csv"],
        &["collide", "convergence", "--resolutions", "4.9", "--out", "conv"],
        &["collide", "convergence", "--resolutions", "1e5", "--points", "2", "--out", "conv"],
        // Each of these allocated gigabytes or ran for minutes before collide.rs bounded them.
        &["collide", "--psi1", "1", "--dt-over-tc", "1e9"],
        &["collide", "convergence", "--resolutions", "1e9", "--out", "conv"],
        &["collide", "convergence", "--points", "1000000", "--out", "conv"],
        &["collide", "sweep", "--points", "1000000", "--out", "s.csv"],
    ];
    let mut failures = Vec::new();
    for c in cases {
        let args: Vec<String> = c.iter().map(|s| s.to_string()).collect();
        if let Err(e) = check(&args) {
            failures.push(e);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
