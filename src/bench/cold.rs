//! `bfa bench --only cold`: each model planned the way a user runs it, a fresh `bfa plan`
//! process per run, beside the same plan made warm in this process, stage by stage.
//!
//! The cold figures come from the plan file the fresh process writes (its own stage timers,
//! [`crate::planfile::PlanFigures`]) and from the process's wall time around it; what the
//! stages do not cover (process start, writing the plan, exit) is the wall time less the
//! stages. The warm figures are the same stages of [`crate::plan::plan`] called again in
//! this process on a model loaded again, after one untimed run. Cold and warm runs alternate,
//! so a change in the machine's load falls on both alike.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use super::{BenchError, median};
use crate::plan::plan;
use crate::planfile::{PlanFigures, PlanFile};

/// Seconds of each stage of one `bfa plan` run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stages {
    /// Reading and checking the model.
    pub load: f64,
    /// The clearance tables.
    pub clearance: f64,
    /// The towers (the off-line part less the clearance tables).
    pub tower: f64,
    /// Verdicts and following (the real-time part).
    pub following: f64,
    /// Exact lengths and qpos.
    pub continuous: f64,
    /// Shortening and timing.
    pub shortening: f64,
    /// Cold: the process's wall time less the stages above (start, writing, exit). Warm:
    /// writing the plan file.
    pub other: f64,
}

impl Stages {
    fn of(f: &PlanFigures) -> Stages {
        Stages {
            load: f.load_seconds,
            clearance: f.clearance_seconds,
            tower: (f.offline_seconds - f.clearance_seconds).max(0.0),
            following: f.realtime_seconds,
            continuous: f.continuous_seconds,
            shortening: f.shortening.as_ref().map_or(0.0, |s| s.seconds),
            other: 0.0,
        }
    }

    /// The planner's stages: everything but process start, model load and writing.
    pub fn compute(&self) -> f64 {
        self.clearance + self.tower + self.following + self.continuous + self.shortening
    }

    fn all(&self) -> [f64; 7] {
        [
            self.load,
            self.clearance,
            self.tower,
            self.following,
            self.continuous,
            self.shortening,
            self.other,
        ]
    }

    /// The median of every stage over `runs`.
    fn median(runs: &[Stages]) -> Stages {
        let m = |i: usize| median(runs.iter().map(|s| s.all()[i]).collect());
        Stages {
            load: m(0),
            clearance: m(1),
            tower: m(2),
            following: m(3),
            continuous: m(4),
            shortening: m(5),
            other: m(6),
        }
    }
}

/// One model's cold and warm figures (medians).
#[derive(Debug, Clone)]
pub struct ColdRow {
    /// Model file stem.
    pub name: String,
    /// "path", "no path" or "no arm-clear path".
    pub verdict: &'static str,
    /// Wall time of the fresh process.
    pub wall: f64,
    /// Its stages.
    pub cold: Stages,
    /// The same stages in this process.
    pub warm: Stages,
}

/// Plan every model `repeat` times as a fresh process of `exe` (this program) and as many
/// times warm, alternating. `threads` and `max_memory` are passed on to `bfa plan`.
pub fn cold_rows(
    models: &[PathBuf],
    exe: &Path,
    (repeat, threads, max_memory): (usize, Option<usize>, Option<u64>),
    mut progress: impl FnMut(&str),
) -> Result<Vec<ColdRow>, BenchError> {
    let dir = std::env::temp_dir().join(format!("bfa-bench-cold-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let out = dir.join("plan.json");
    let opts = super::limited(max_memory);
    let mut rows = Vec::with_capacity(models.len());
    for model in models {
        progress(&format!("cold runs of {}", model.display()));
        // One untimed warm run first: what stays warm in a process is then warm.
        let loaded = crate::mjcf::load(model)?;
        plan(&loaded.scene, &opts, |_| {})?;
        let (mut cold, mut warm, mut walls) = (Vec::new(), Vec::new(), Vec::new());
        let mut verdict = "path";
        for _ in 0..repeat.max(1) {
            let (wall, p) = fresh_plan(exe, model, &out, (threads, max_memory))?;
            let mut s = Stages::of(&p.figures);
            s.other = (wall - s.load - s.compute()).max(0.0);
            verdict = super::verdict_word(&p.verdict);
            cold.push(s);
            walls.push(wall);
            let t0 = Instant::now();
            let loaded = crate::mjcf::load(model)?;
            let load = t0.elapsed().as_secs_f64();
            let p = plan(&loaded.scene, &opts, |_| {})?;
            let t1 = Instant::now();
            let json = serde_json::to_string_pretty(&p).map_err(std::io::Error::other)?;
            std::fs::write(&out, json + "\n")?;
            let mut s = Stages::of(&p.figures);
            (s.load, s.other) = (load, t1.elapsed().as_secs_f64());
            warm.push(s);
        }
        rows.push(ColdRow {
            name: super::stem(model),
            verdict,
            wall: median(walls),
            cold: Stages::median(&cold),
            warm: Stages::median(&warm),
        });
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(rows)
}

/// One `bfa plan` in a fresh process: its wall time and the plan it wrote.
fn fresh_plan(
    exe: &Path,
    model: &Path,
    out: &Path,
    (threads, max_memory): (Option<usize>, Option<u64>),
) -> Result<(f64, PlanFile), BenchError> {
    let mut cmd = Command::new(exe);
    cmd.arg("plan")
        .arg(model)
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    if let Some(n) = threads {
        cmd.arg("--threads").arg(n.to_string());
    }
    if let Some(m) = max_memory {
        cmd.arg("--max-memory").arg(m.to_string());
    }
    let t0 = Instant::now();
    let run = cmd.output()?;
    let wall = t0.elapsed().as_secs_f64();
    // 0: a path; 3: no path; 4: no arm-clear path. Anything else is the model's error.
    if !matches!(run.status.code(), Some(0 | 3 | 4)) {
        return Err(BenchError::Fresh {
            model: model.to_path_buf(),
            status: run.status.to_string(),
            stderr: String::from_utf8_lossy(&run.stderr).trim().to_string(),
        });
    }
    let text = std::fs::read_to_string(out)?;
    let p: PlanFile = serde_json::from_str(&text).map_err(|e| BenchError::Fresh {
        model: model.to_path_buf(),
        status: run.status.to_string(),
        stderr: format!("unreadable plan file {}: {e}", out.display()),
    })?;
    Ok((wall, p))
}

/// The cold table: per model a cold line and a warm line, seconds by stage, and the ratio of
/// the cold compute (every stage but load, and process start and writing) to the warm one.
pub fn cold_table(rows: &[ColdRow]) -> String {
    let mut s = String::from(
        "\ncold runs: a fresh `bfa plan` process per run against the same plan warm in this process (medians; seconds)\n",
    );
    s += &format!(
        "{:<38} {:<5} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8} {:>7}\n",
        "model",
        "run",
        "wall",
        "load",
        "clear",
        "tower",
        "follow",
        "contin",
        "short",
        "other",
        "compute",
        "cold/w"
    );
    for r in rows {
        for (what, st, wall) in [("cold", &r.cold, r.wall), ("warm", &r.warm, f64::NAN)] {
            let name = if what == "cold" {
                format!("{} ({})", r.name, r.verdict)
            } else {
                String::new()
            };
            let ratio = if what == "cold" && r.warm.compute() > 0.0 {
                format!("{:.2}x", r.cold.compute() / r.warm.compute())
            } else {
                String::new()
            };
            let wall = if wall.is_nan() {
                "-".to_string()
            } else {
                format!("{wall:.4}")
            };
            let a = st.all();
            s += &format!(
                "{name:<38} {what:<5} {wall:>7} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>8.4} {ratio:>7}\n",
                a[0],
                a[1],
                a[2],
                a[3],
                a[4],
                a[5],
                a[6],
                st.compute()
            );
        }
    }
    s += "  compute: clearance + tower + following + continuous + shortening (everything but process start, model load and writing); other: cold, wall less the stages (process start, writing, exit); warm, writing the plan\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_of_a_plan_split_the_off_line_part_and_sum_to_compute() {
        let f = PlanFigures {
            load_seconds: 0.01,
            clearance_seconds: 0.002,
            offline_seconds: 0.03,
            realtime_seconds: 0.1,
            continuous_seconds: 0.02,
            ..PlanFigures::default()
        };
        let s = Stages::of(&f);
        assert!((s.tower - 0.028).abs() < 1e-12);
        assert!((s.compute() - 0.15).abs() < 1e-12);
        let m = Stages::median(&[s, Stages { load: 1.0, ..s }, Stages { load: 0.5, ..s }]);
        assert_eq!(m.load, 0.5);
    }
}
