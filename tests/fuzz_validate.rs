//! A seeded fuzz test of the suite loader: mutants of the shipped suites (benchmarks/*.yaml) and
//! baselines (baselines/*.json, fed to the loader as YAML text) go through the function
//! `bench validate` uses, each in a thread under a deadline. Every mutant must give either a
//! clean error with a file position (line:column) or a valid suite: never a panic, an abort or
//! a hang.

use mecbench::suite::{self, SuiteError};
use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The fixed seed of the mutator (change it to explore; CI runs this one).
const SEED: u64 = 0x6d65_6362_656e_6368;

/// Mutants per run.
const MUTANTS: usize = 600;

/// The time one mutant may take: a valid learners.yaml builds 16 networks in its dry check
/// (about 1 s on a busy 2-core machine), a hang never ends.
const DEADLINE: Duration = Duration::from_secs(5);

/// The texts the mutants start from.
const SOURCES: &[(&str, &str)] = &[
    ("smoke.yaml", include_str!("../benchmarks/smoke.yaml")),
    ("greedy.yaml", include_str!("../benchmarks/greedy.yaml")),
    ("learners.yaml", include_str!("../benchmarks/learners.yaml")),
    ("quick.yaml", include_str!("../benchmarks/quick.yaml")),
    ("medium.yaml", include_str!("../benchmarks/medium.yaml")),
    ("paper.yaml", include_str!("../benchmarks/paper.yaml")),
    (
        "schedulers.yaml",
        include_str!("../benchmarks/schedulers.yaml"),
    ),
    ("smoke.json", include_str!("../baselines/smoke.json")),
    ("quick.json", include_str!("../baselines/quick.json")),
];

/// SplitMix64: a small, fixed, portable generator.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn pick<'a, T>(&mut self, xs: &'a [T]) -> &'a T {
        &xs[self.below(xs.len())]
    }

    fn pick_str(&mut self, xs: &[&'static str]) -> &'static str {
        xs[self.below(xs.len())]
    }
}

const EXTREMES: &[&str] = &[
    "1e308",
    "1.0e308",
    "-1e308",
    "-0",
    "-0.0",
    "NaN",
    ".nan",
    ".inf",
    "-.inf",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "1000000000000",
    "100000",
    "10000000",
    "0",
    "-1",
    "1e-300",
    "0.0000001",
    "4.9e-324",
    "99999999999999999999999999",
];

const OTHER_TYPES: &[&str] = &[
    "[]",
    "{}",
    "ten",
    "true",
    "null",
    "~",
    "\"1\"",
    "[1, 2]",
    "{kind: tour}",
    "!!binary aGVsbG8=",
    "*anchor",
    "&a [*a]",
];

const UNICODE: &[&str] = &[
    "é",
    "\u{202e}",
    "\u{feff}",
    "\u{0}",
    "💥",
    "日本",
    "\u{fffd}",
    "\t",
    "\r",
    "ｋｉｎｄ",
];

/// The char boundary at or before `i`.
fn floor_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The byte ranges of the numbers in `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric()) {
            let start = if i > 0 && b[i - 1] == b'-' { i - 1 } else { i };
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b"._eE".contains(&b[j])) {
                j += 1;
            }
            out.push((start, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The byte ranges of the scalar values after `key: ` in `text`.
fn values(text: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (i, _) in text.match_indices(": ") {
        let start = i + 2;
        let end = text[start..]
            .find([',', '}', '\n', ']'])
            .map_or(text.len(), |e| start + e);
        if end > start {
            out.push((start, end));
        }
    }
    out
}

/// Replaces one of the byte ranges `ranges` of `text` (drawn first) with one of `choices`
/// (drawn second): the mutation's name, `done`; or `none` (and `text` as it was) when there is
/// no range.
fn replace_one(
    rng: &mut SplitMix64,
    text: &mut String,
    ranges: &[(usize, usize)],
    choices: &[&'static str],
    [done, none]: [&'static str; 2],
) -> &'static str {
    if ranges.is_empty() {
        return none;
    }
    let (a, b) = *rng.pick(ranges);
    let v = rng.pick_str(choices);
    text.replace_range(a..b, v);
    done
}

/// Applies one random mutation to `text`; returns its name.
fn mutate_once(rng: &mut SplitMix64, text: &mut String) -> &'static str {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match rng.below(10) {
        0 if !lines.is_empty() => {
            let k = rng.below(lines.len());
            *text = lines
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != k)
                .map(|(_, l)| *l)
                .collect();
            "delete a line"
        }
        1 if !lines.is_empty() => {
            let k = rng.below(lines.len());
            let mut out = String::new();
            for (i, l) in lines.iter().enumerate() {
                out.push_str(l);
                if i == k {
                    if !l.ends_with('\n') {
                        out.push('\n');
                    }
                    out.push_str(l);
                }
            }
            *text = out;
            "duplicate a line"
        }
        2 => {
            let ranges = numbers(text);
            replace_one(
                rng,
                text,
                &ranges,
                EXTREMES,
                ["extreme number", "no number"],
            )
        }
        3 => {
            let ranges = values(text);
            replace_one(rng, text, &ranges, OTHER_TYPES, ["swap a type", "no value"])
        }
        4 => {
            let depth = *rng.pick(&[70, 200, 5_000, 100_000]);
            let at = floor_boundary(text, rng.below(text.len() + 1));
            let open = *rng.pick(&["[", "{a: ", "- ", "[{", "\n "]);
            let nest = open.repeat(depth);
            text.insert_str(at, &nest);
            "huge nesting"
        }
        5 => {
            let at = floor_boundary(text, rng.below(text.len() + 1));
            text.truncate(at);
            "truncate"
        }
        6 => {
            let n = 1 + rng.below(16);
            let bytes: Vec<u8> = (0..n).map(|_| (rng.next() & 0xff) as u8).collect();
            let garbage = String::from_utf8_lossy(&bytes).into_owned();
            let at = floor_boundary(text, rng.below(text.len() + 1));
            text.insert_str(at, &garbage);
            "garbage bytes"
        }
        7 => {
            let at = floor_boundary(text, rng.below(text.len() + 1));
            let u = rng.pick_str(UNICODE);
            text.insert_str(at, u);
            "unicode"
        }
        8 => {
            // An extreme value for a key that sizes the work.
            let key = *rng.pick(&[
                "gds",
                "slots",
                "altitude_m",
                "eval_episodes",
                "pitch_m",
                "area_m",
                "slot_s",
                "hidden",
                "num_envs",
                "max_radius_m",
                "radius_m",
                "speed_mps",
            ]);
            let v = *rng.pick(EXTREMES);
            match text.find(&format!("{key}: ")) {
                Some(i) => {
                    let start = i + key.len() + 2;
                    let end = text[start..]
                        .find([',', '}', '\n'])
                        .map_or(text.len(), |e| start + e);
                    text.replace_range(start..end, v);
                }
                None => match text.find("env: {") {
                    Some(i) => text.insert_str(i + 6, &format!("{key}: {v}, ")),
                    None => text.push_str(&format!("\n{key}: {v}\n")),
                },
            }
            "extreme value of a sizing key"
        }
        _ => {
            // Duplicate a top-level key.
            match lines.iter().find(|l| !l.starts_with([' ', '#', '-'])) {
                Some(l) => {
                    let l = l.to_string();
                    text.push_str(&l);
                    "duplicate a top-level key"
                }
                None => "no top-level key",
            }
        }
    }
}

enum Outcome {
    Valid,
    Positioned,
}

/// Runs the loader on one mutant in a thread under [`DEADLINE`].
fn check_one(name: &str, text: String) -> (Outcome, Duration) {
    let (tx, rx) = mpsc::channel();
    let t0 = Instant::now();
    let label = name.to_string();
    let shown = head(&text).to_string();
    std::thread::Builder::new()
        .name(label)
        .spawn(move || {
            let r =
                std::panic::catch_unwind(|| match suite::parse(&text, Path::new("mutant.yaml")) {
                    Ok(_) => Ok(Outcome::Valid),
                    Err(SuiteError::Invalid {
                        location: Some(_), ..
                    }) => Ok(Outcome::Positioned),
                    Err(e) => Err(format!("error without a position: {e}")),
                });
            let r = r.unwrap_or_else(|p| {
                let msg = p
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default();
                Err(format!("panic: {msg}"))
            });
            let _ = tx.send((r, text));
        })
        .expect("spawn");
    match rx.recv_timeout(DEADLINE) {
        Ok((Ok(o), _)) => (o, t0.elapsed()),
        Ok((Err(why), text)) => panic!("{name}: {why}\n--- mutant ---\n{}", head(&text)),
        Err(_) => {
            panic!("{name}: no answer within {DEADLINE:?} (a hang?)\n--- mutant ---\n{shown}")
        }
    }
}

/// The start of a mutant, for a failure message.
fn head(text: &str) -> &str {
    &text[..floor_boundary(text, 2000)]
}

#[test]
fn mutants_of_the_shipped_suites_validate_or_fail_cleanly() {
    // MECBENCH_FUZZ_SEED and MECBENCH_FUZZ_MUTANTS explore beyond CI's fixed run.
    let seed = std::env::var("MECBENCH_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(SEED);
    let mutants = std::env::var("MECBENCH_FUZZ_MUTANTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(MUTANTS);
    let mut rng = SplitMix64(seed);
    let t0 = Instant::now();
    let (mut valid, mut errors) = (0usize, 0usize);
    let mut slowest = (Duration::ZERO, String::new());
    let verbose = std::env::var_os("MECBENCH_FUZZ_VERBOSE").is_some();
    for k in 0..mutants {
        let (src, base) = *rng.pick(SOURCES);
        let mut text = base.to_string();
        let n = 1 + rng.below(3);
        let ops: Vec<&str> = (0..n).map(|_| mutate_once(&mut rng, &mut text)).collect();
        let name = format!("mutant {k} of {src} ({})", ops.join(", "));
        if verbose {
            // An abort kills the whole test: with the variable set, the last name shown is it.
            eprintln!("{name}");
        }
        let (o, dt) = check_one(&name, text);
        match o {
            Outcome::Valid => valid += 1,
            Outcome::Positioned => errors += 1,
        }
        if dt > slowest.0 {
            slowest = (dt, name);
        }
    }
    println!(
        "fuzz_validate: seed {seed}: {mutants} mutants: {errors} errors with a position, {valid} valid; \
         slowest {:.3} s ({}); total {:.1} s",
        slowest.0.as_secs_f64(),
        slowest.1,
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(valid + errors, mutants);
    assert!(
        errors > mutants / 4,
        "too few errors: the mutator is too gentle"
    );
}

#[test]
fn the_unmutated_suites_are_valid() {
    for (name, text) in SOURCES.iter().filter(|(n, _)| n.ends_with(".yaml")) {
        let (o, _) = check_one(name, text.to_string());
        assert!(matches!(o, Outcome::Valid), "{name}");
    }
}
