//! One run of the `bfa` binary with a time limit and a memory watchdog: the child is polled
//! with `try_wait` and killed past the limit (no extra crate). Its stdout and stderr go to
//! files beside the inputs, so a child that prints a lot never blocks on a full pipe.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// How one run ended.
#[derive(Debug, Clone)]
pub struct Run {
    /// The command line (program name `bfa` and arguments), for the failure message.
    pub line: String,
    /// The exit code, when the child exited by itself.
    pub code: Option<i32>,
    /// The signal that ended it, when one did (and it was not our kill).
    pub signal: Option<i32>,
    /// Killed by us at the time limit.
    pub timed_out: bool,
    /// Killed by us at the memory limit (kB of resident memory seen).
    pub over_memory: Option<u64>,
    /// Wall seconds.
    pub secs: f64,
    /// Standard error (lossy UTF-8).
    pub stderr: String,
}

impl Run {
    /// The exit code, or -1 for any other end (signal, kill).
    pub fn code(&self) -> i32 {
        self.code.unwrap_or(-1)
    }
}

/// Resident memory of `pid` in kB (VmRSS), when /proc tells it.
fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Run `bfa args` in `dir` (stdout and stderr into `dir/<tag>.out` and `dir/<tag>.err`),
/// killing it after `limit` or when its resident memory passes `max_rss_kb`.
pub fn run(dir: &Path, tag: &str, args: &[String], limit: Duration, max_rss_kb: u64) -> Run {
    use std::os::unix::process::ExitStatusExt;
    let out = std::fs::File::create(dir.join(format!("{tag}.out"))).expect("stdout file");
    let err_path = dir.join(format!("{tag}.err"));
    let err = std::fs::File::create(&err_path).expect("stderr file");
    let t0 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_bfa"))
        .args(args)
        // A panic's message without the backtrace (symbolising one takes seconds).
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::from(out))
        .stderr(Stdio::from(err))
        .spawn()
        .expect("start bfa");
    let (mut timed_out, mut over_memory) = (false, None);
    let mut polls = 0u32;
    let status = loop {
        if let Some(st) = child.try_wait().expect("poll bfa") {
            break st;
        }
        if t0.elapsed() > limit {
            timed_out = true;
        } else if polls.is_multiple_of(8)
            && let Some(kb) = rss_kb(child.id()).filter(|&kb| kb > max_rss_kb)
        {
            over_memory = Some(kb);
        }
        if timed_out || over_memory.is_some() {
            let _ = child.kill();
            break child.wait().expect("reap bfa");
        }
        polls += 1;
        // Short runs (most take 10-50 ms) are seen soon; long ones cost little polling.
        let pause = if polls < 50 { 1 } else { 5 };
        std::thread::sleep(Duration::from_millis(pause));
    };
    let killed = timed_out || over_memory.is_some();
    let stderr = std::fs::read(&err_path).unwrap_or_default();
    Run {
        line: std::iter::once("bfa".to_string())
            .chain(args.iter().cloned())
            .collect::<Vec<_>>()
            .join(" "),
        code: status.code(),
        signal: if killed { None } else { status.signal() },
        timed_out,
        over_memory,
        secs: t0.elapsed().as_secs_f64(),
        stderr: String::from_utf8_lossy(&stderr).into_owned(),
    }
}
