//! Running the suite: shards, one case's plan -> validate -> record (`observe`, `run_case`),
//! [`run`] over every case on one rayon pool, and the summary ([`table`], [`tally`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use super::CheckError;
use super::case::{Case, Entry, Verdict};
use super::expect::compare;
use crate::harness::{Report, ValidateOptions, validate};
use crate::plan::{PlanOptions, plan};
use crate::planfile::{PlanFile, VerdictInfo};

/// A shard of the suite: the `index`-th (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = CheckError;
    fn from_str(s: &str) -> Result<Self, CheckError> {
        let bad = || CheckError::BadShard {
            text: s.to_string(),
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The entries of one shard: with the entries sorted by name, entry k belongs to shard
/// `k mod N + 1`, so every case is in exactly one shard and the split only depends on the
/// names.
pub fn select_shard(entries: Vec<Entry>, shard: Shard) -> Vec<Entry> {
    entries
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % shard.count == shard.index - 1)
        .map(|(_, e)| e)
        .collect()
}

/// What one case produced.
#[derive(Debug, Clone)]
pub struct Observed {
    /// The plan (timing figures as measured).
    pub plan: PlanFile,
    /// The validation report (a path only).
    pub report: Option<Report>,
}

impl Observed {
    pub(super) fn verdict(&self) -> Verdict {
        match self.plan.verdict {
            VerdictInfo::Path => Verdict::Path,
            VerdictInfo::NoPath { .. } => Verdict::NoPath,
        }
    }

    /// Joint-range violations of the report (0 without one).
    pub(super) fn range_violations(&self) -> usize {
        self.report
            .as_ref()
            .map_or(0, |r| r.joint_range_violations.len())
    }

    /// Events per class with at least one event.
    pub(super) fn counts(&self) -> BTreeMap<String, u64> {
        let mut m = BTreeMap::new();
        if let Some(r) = &self.report {
            for (k, c) in &r.classes {
                if c.count > 0 {
                    m.insert(k.clone(), c.count as u64);
                }
            }
        }
        m
    }

    /// A one-line summary: verdict, steps, contacts, arm-obstacle clearance.
    pub fn summary(&self) -> String {
        match &self.plan.verdict {
            VerdictInfo::NoPath {
                reason,
                manipulator,
                ..
            } => {
                let prefix = format!("no path for manipulator '{manipulator}': ");
                let r = reason.strip_prefix(&prefix).unwrap_or(reason);
                format!("no path ('{manipulator}'): {}", shorten(r, 90))
            }
            VerdictInfo::Path => {
                let counts = self.counts();
                let contacts = if counts.is_empty() {
                    "no contacts".to_string()
                } else {
                    counts
                        .iter()
                        .map(|(k, n)| format!("{k} {n}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let clear = self
                    .report
                    .as_ref()
                    .and_then(|r| r.min_clearance.get("arm-obstacle"))
                    .map(|c| format!(", arm-obstacle clearance {:.4} m", c.distance))
                    .unwrap_or_default();
                format!("path, {} steps, {contacts}{clear}", self.plan.steps.len())
            }
        }
    }
}

fn shorten(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let t: String = s.chars().take(n).collect();
        format!("{t}...")
    }
}

/// How a case ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// It met its expectation.
    Pass,
    /// It did not: what changed, one message per difference.
    Fail(Vec<String>),
    /// The case could not run (bad case file, model or settings): why.
    Broken(String),
}

/// The result of one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Case file.
    pub path: PathBuf,
    /// Pass, fail or broken.
    pub outcome: Outcome,
    /// The plan and report (none when broken).
    pub observed: Option<Observed>,
    /// Seconds for this case (plan + validate + recording).
    pub seconds: f64,
    /// The recording written for a failing case.
    pub recording: Option<PathBuf>,
}

impl CaseResult {
    /// The case's line: outcome, name, summary or what changed, and the recording.
    pub fn line(&self) -> String {
        let (tag, text) = match &self.outcome {
            Outcome::Pass => (
                "ok",
                self.observed
                    .as_ref()
                    .map(Observed::summary)
                    .unwrap_or_default(),
            ),
            Outcome::Fail(msgs) => {
                let mut t = msgs.join("; ");
                if let Some(r) = &self.recording {
                    t.push_str(&format!("; recording {}", r.display()));
                }
                ("FAIL", t)
            }
            Outcome::Broken(m) => ("BROKEN", m.clone()),
        };
        format!("{tag:<6} {:<32} {text} ({:.2} s)", self.name, self.seconds)
    }
}

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Cases run at once (threads of the pool that also runs the planner's and the
    /// harness's inner parallelism); 0 = all cores.
    pub jobs: usize,
    /// Write the plan, report and Rerun recording of every failing case here.
    pub record_failures: Option<PathBuf>,
    /// Write every case's plan (timing figures zeroed) and report here.
    pub keep_plans: Option<PathBuf>,
    /// Memory limit of the whole run (`--max-memory`; default: the available memory): each
    /// case plans under its share, this divided by the cases run at once.
    pub max_memory: Option<u64>,
}

/// The plan with every timing figure zeroed (and no peak memory), so that plans of two runs
/// compare byte for byte.
pub fn without_timings(plan: &PlanFile) -> PlanFile {
    let mut p = plan.clone();
    let f = &mut p.figures;
    f.load_seconds = 0.0;
    f.clearance_seconds = 0.0;
    f.offline_seconds = 0.0;
    f.realtime_seconds = 0.0;
    f.continuous_seconds = 0.0;
    f.peak_rss_bytes = None;
    if let Some(s) = &mut f.shortening {
        s.seconds = 0.0;
    }
    for m in &mut f.manipulators {
        m.offline_seconds = 0.0;
        m.realtime_seconds = 0.0;
    }
    p
}

/// Write `v` as pretty JSON (and a newline) to `path`.
pub(super) fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), CheckError> {
    let text = serde_json::to_string_pretty(v).map_err(|error| CheckError::Encode {
        path: path.to_path_buf(),
        error,
    })?;
    std::fs::write(path, text + "\n").map_err(|error| CheckError::Write {
        path: path.to_path_buf(),
        error,
    })
}

/// Write `<name>.plan.json` (timings zeroed) and `<name>.report.json` into `dir`.
fn write_outputs(dir: &Path, name: &str, obs: &Observed) -> Result<(), CheckError> {
    std::fs::create_dir_all(dir).map_err(|error| CheckError::CreateDir {
        path: dir.to_path_buf(),
        error,
    })?;
    write_json(
        &dir.join(format!("{name}.plan.json")),
        &without_timings(&obs.plan),
    )?;
    if let Some(r) = &obs.report {
        write_json(&dir.join(format!("{name}.report.json")), r)?;
    }
    Ok(())
}

/// Plan and validate one case; errors name the case file `path`.
fn observe(
    case: &Case,
    path: &Path,
    max_memory: Option<u64>,
) -> Result<(crate::mjcf::LoadedModel, Observed), CheckError> {
    let model = crate::mjcf::load(&case.model_path).map_err(|error| CheckError::Load {
        case: path.to_path_buf(),
        error,
    })?;
    let opts = PlanOptions {
        cell: case.file.plan.cell,
        margin: case.file.plan.margin,
        max_memory,
        allow_arm_contacts: case.file.plan.allow_arm_contacts,
        arm_margin: None,

        ..PlanOptions::default()
    };
    let plan = plan(&model.scene, &opts, |_| {}).map_err(|error| CheckError::Plan {
        case: path.to_path_buf(),
        model: case.model_path.clone(),
        error: Box::new(error),
    })?;
    let report = match plan.verdict {
        VerdictInfo::Path => Some(
            validate(&model, &plan, &ValidateOptions::default()).map_err(|error| {
                CheckError::Validate {
                    case: path.to_path_buf(),
                    error,
                }
            })?,
        ),
        VerdictInfo::NoPath { .. } => None,
    };
    Ok((model, Observed { plan, report }))
}

fn run_case(entry: &Entry, opts: &RunOptions) -> CaseResult {
    let t0 = Instant::now();
    let mut result = CaseResult {
        name: entry.name.clone(),
        path: entry.path.clone(),
        outcome: Outcome::Pass,
        observed: None,
        seconds: 0.0,
        recording: None,
    };
    let case = match &entry.case {
        Ok(c) => c,
        Err(m) => {
            result.outcome = Outcome::Broken(m.to_string());
            return result;
        }
    };
    let (model, obs) = match observe(case, &entry.path, opts.max_memory) {
        Ok(x) => x,
        Err(m) => {
            result.outcome = Outcome::Broken(m.to_string());
            result.seconds = t0.elapsed().as_secs_f64();
            return result;
        }
    };
    let mut msgs = match &case.file.expect {
        Some(e) => compare(e, &obs),
        None => vec!["no expectation yet (run with --bless to write one)".to_string()],
    };
    if let Some(dir) = &opts.keep_plans
        && let Err(e) = write_outputs(dir, &entry.name, &obs)
    {
        msgs.push(e.to_string());
    }
    if !msgs.is_empty()
        && let Some(dir) = &opts.record_failures
    {
        let rrd = dir.join(format!("{}.rrd", entry.name));
        match write_outputs(dir, &entry.name, &obs).and_then(|()| {
            crate::record::save(&rrd, &model, &obs.plan, obs.report.as_ref()).map_err(|error| {
                CheckError::Record {
                    path: rrd.clone(),
                    error,
                }
            })
        }) {
            Ok(()) => result.recording = Some(rrd),
            Err(e) => msgs.push(e.to_string()),
        }
    }
    if !msgs.is_empty() {
        result.outcome = Outcome::Fail(msgs);
    }
    result.observed = Some(obs);
    result.seconds = t0.elapsed().as_secs_f64();
    result
}

/// Run every entry (in parallel, `opts.jobs` threads) and return the results in the
/// entries' order. `on_line` gets each case's [`CaseResult::line`] in that order as soon as
/// it and every case before it are done.
pub fn run(
    entries: &[Entry],
    opts: &RunOptions,
    on_line: impl Fn(&str) + Sync,
) -> Result<Vec<CaseResult>, CheckError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .stack_size(16 << 20)
        .build()
        .map_err(|error| CheckError::Pool {
            jobs: opts.jobs,
            error,
        })?;
    // Each case plans under its share of the memory limit (the default, the available
    // memory, is read by each plan as it starts).
    let opts = &RunOptions {
        max_memory: opts
            .max_memory
            .map(|m| m / pool.current_num_threads().max(1) as u64),
        ..opts.clone()
    };
    // Lines are printed in case order: done results wait here for the ones before them.
    let pending: Mutex<(usize, BTreeMap<usize, String>)> = Mutex::new((0, BTreeMap::new()));
    let results = pool.install(|| {
        entries
            .par_iter()
            .enumerate()
            .map(|(k, e)| {
                // A panic in the planner or harness is that case's regression, not the end
                // of the suite.
                let r =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_case(e, opts)))
                        .unwrap_or_else(|p| {
                            let msg = p
                                .downcast_ref::<String>()
                                .cloned()
                                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                                .unwrap_or_default();
                            CaseResult {
                                name: e.name.clone(),
                                path: e.path.clone(),
                                outcome: Outcome::Fail(vec![format!("bfa panicked: {msg}")]),
                                observed: None,
                                seconds: 0.0,
                                recording: None,
                            }
                        });
                let mut g = pending.lock().unwrap_or_else(|p| p.into_inner());
                g.1.insert(k, r.line());
                loop {
                    let next = g.0;
                    match g.1.remove(&next) {
                        Some(line) => {
                            on_line(&line);
                            g.0 += 1;
                        }
                        None => break,
                    }
                }
                r
            })
            .collect()
    });
    Ok(results)
}

/// The summary table: one row per case.
pub fn table(results: &[CaseResult]) -> String {
    let mut s = format!(
        "{:<32} {:<8} {:>6} {:>10} {:>10} {:>10} {:>12} {:>7}  {}\n",
        "case",
        "verdict",
        "steps",
        "arm-obst",
        "self",
        "inter-man",
        "clearance m",
        "secs",
        "result"
    );
    for r in results {
        let (verdict, steps, counts, clear) = match &r.observed {
            None => ("-", "-".to_string(), BTreeMap::new(), "-".to_string()),
            Some(o) => (
                o.verdict().name(),
                o.plan.steps.len().to_string(),
                o.counts(),
                o.report
                    .as_ref()
                    .and_then(|r| r.min_clearance.get("arm-obstacle"))
                    .map_or("-".to_string(), |c| format!("{:.4}", c.distance)),
            ),
        };
        let n = |k: &str| counts.get(k).copied().unwrap_or(0).to_string();
        let result = match &r.outcome {
            Outcome::Pass => "ok",
            Outcome::Fail(_) => "FAIL",
            Outcome::Broken(_) => "BROKEN",
        };
        s.push_str(&format!(
            "{:<32} {:<8} {:>6} {:>10} {:>10} {:>10} {:>12} {:>7.2}  {result}\n",
            r.name,
            verdict,
            steps,
            n("arm-obstacle"),
            n("self"),
            n("inter-manipulator"),
            clear,
            r.seconds
        ));
    }
    s
}

/// Counts of (passed, failed, broken).
pub fn tally(results: &[CaseResult]) -> (usize, usize, usize) {
    let mut t = (0, 0, 0);
    for r in results {
        match r.outcome {
            Outcome::Pass => t.0 += 1,
            Outcome::Fail(_) => t.1 += 1,
            Outcome::Broken(_) => t.2 += 1,
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries() -> Vec<Entry> {
        (0..10)
            .map(|k| Entry {
                name: format!("c{k}"),
                path: PathBuf::from(format!("c{k}.json")),
                case: Err(CheckError::NotFound {
                    path: PathBuf::from(format!("c{k}.json")),
                }),
            })
            .collect()
    }

    #[test]
    fn shards_parse_and_partition() {
        assert_eq!(
            "2/3".parse::<Shard>().ok(),
            Some(Shard { index: 2, count: 3 })
        );
        for bad in ["0/3", "4/3", "1/0", "x", "1/", "/3", "-1/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        assert_eq!(
            "4/3".parse::<Shard>().unwrap_err().to_string(),
            "'4/3' is not a shard: write I/N with 1 <= I <= N, e.g. 2/3"
        );
        let mut seen: Vec<String> = (1..=3)
            .flat_map(|i| select_shard(entries(), Shard { index: i, count: 3 }))
            .map(|e| e.name)
            .collect();
        seen.sort();
        let mut all: Vec<String> = entries().into_iter().map(|e| e.name).collect();
        all.sort();
        assert_eq!(seen, all);
    }
}
