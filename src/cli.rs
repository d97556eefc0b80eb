//! The command line's value parsers and the thread count rule (clap `value_parser`s: a bad
//! value is exit 2 with a message that names the flag).

/// `--arm-margin`: a finite number of metres, zero or more.
pub(crate) fn parse_arm_margin(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "'{s}' is not a gap in metres (a finite number, 0 or more)"
        )),
    }
}

/// `--joint-speed`, `--joint-accel`: a finite number above 0.
pub(crate) fn parse_limit(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' is not a limit (a finite number above 0)")),
    }
}

/// The one rule of `--threads` (every subcommand) and `--jobs` (check): a whole number of at
/// least 1. 0 is bad input (exit 2) everywhere; leave the flag out for all cores. A count above
/// the machine's cores is capped ([`cap_threads`]).
pub(crate) fn parse_threads(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number of threads"))?;
    if n == 0 {
        return Err("must be at least 1 (leave the flag out to use all cores)".to_string());
    }
    Ok(n)
}

/// A thread count capped at the machine's cores, with a note on stderr when capped: more
/// threads than cores only cost start-up time and memory (a typo such as 100000 would start
/// that many). Results are the same for any count.
pub(crate) fn cap_threads(flag: &str, n: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    if n > cores {
        eprintln!("note: {flag} {n} is more than this machine's {cores} cores; using {cores}");
        cores
    } else {
        n
    }
}

/// Size rayon's global pool (`--threads`, already checked by [`parse_threads`] and capped by
/// [`cap_threads`]); none keeps the default (all cores). Its workers get the main thread's
/// stack size (8 MiB): `bfa plan` runs the whole planner on one of them.
pub(crate) fn use_threads(threads: Option<usize>) {
    let mut pool = rayon::ThreadPoolBuilder::new().stack_size(8 << 20);
    if let Some(n) = threads {
        pool = pool.num_threads(cap_threads("--threads", n));
    }
    let _ = pool.build_global();
}

/// Parse a byte count with an optional K, M, G or T suffix (powers of 1024).
pub(crate) fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (num, mul) = match t.chars().last() {
        Some('K' | 'k') => (&t[..t.len() - 1], 1u64 << 10),
        Some('M' | 'm') => (&t[..t.len() - 1], 1 << 20),
        Some('G' | 'g') => (&t[..t.len() - 1], 1 << 30),
        Some('T' | 't') => (&t[..t.len() - 1], 1 << 40),
        _ => (t, 1),
    };
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{s}' is not a byte count (examples: 800M, 4G)"))?;
    if !v.is_finite() || v <= 0.0 {
        return Err(format!("'{s}' must be positive"));
    }
    Ok((v * mul as f64) as u64)
}

/// The progress bar of `bfa plan` (clearance and tower, counted in arms); hidden when `quiet`.
pub(crate) fn arms_bar(quiet: bool) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressStyle};
    if quiet {
        return ProgressBar::hidden();
    }
    let b = ProgressBar::new(0);
    b.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:30}] {pos}/{len} arms ({elapsed})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    b
}
