//! `bfa check`: the collision-regression suite over `validation/`.
//!
//! A case is one JSON file (format in `validation/README.md`): a model, optional planner
//! settings and the expected outcome — the verdict, the contact classes validation must show
//! (exactly), and optional bounds. [`discover`] reads the case files, [`select_shard`] splits
//! them for a CI matrix, [`run`] plans and validates every case in parallel (records a failing
//! one), [`bless`] rewrites expectations from the results, and [`junit`] writes JUnit XML.
//!
//! Everything here is deterministic: cases are sorted by name, results come back in that
//! order, and the plans and reports are the same for any `--jobs`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::harness::{Class, Report, ValidateOptions, validate};
use crate::plan::{PlanOptions, plan};
use crate::planfile::{PlanFile, VerdictInfo};

/// The contact classes a case may name (the report's class names).
pub const CLASSES: [Class; 5] = [
    Class::ArmObstacle,
    Class::SelfCollision,
    Class::InterManipulator,
    Class::WorkpieceObstacle,
    Class::WorkpieceArm,
];

fn known_class(name: &str) -> bool {
    CLASSES.iter().any(|c| c.name() == name)
}

fn class_list() -> String {
    CLASSES.map(|c| c.name()).join(", ")
}

/// One case file as written on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// Free text: what the case is about.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The MJCF model, relative to the case file's folder.
    pub model: String,
    /// Planner settings (the model's `<custom>` values otherwise).
    #[serde(default, skip_serializing_if = "PlanSettings::is_default")]
    pub plan: PlanSettings,
    /// The expected outcome; a case without one fails until it is blessed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expect: Option<Expect>,
}

/// Planner settings of a case.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanSettings {
    /// Grid cell in metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<f64>,
    /// Safety margin in metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
}

impl PlanSettings {
    fn is_default(&self) -> bool {
        *self == PlanSettings::default()
    }
}

/// The verdict a case expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// A path.
    Path,
    /// No path at this resolution.
    NoPath,
}

impl Verdict {
    fn name(self) -> &'static str {
        match self {
            Verdict::Path => "path",
            Verdict::NoPath => "no-path",
        }
    }
}

/// What a no-path verdict must say.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoPathExpect {
    /// The manipulator that blocks.
    pub manipulator: String,
    /// Text the reason must contain (the whole reason or a stable part of it).
    pub reason: String,
}

/// The expected number of events of one contact class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Count {
    /// Exactly this many events.
    Exact(u64),
    /// At least one event (`"present"`).
    Present,
}

impl Serialize for Count {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Count::Exact(n) => s.serialize_u64(*n),
            Count::Present => s.serialize_str("present"),
        }
    }
}

impl<'de> Deserialize<'de> for Count {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        match &v {
            serde_json::Value::Number(n) if n.as_u64().is_some() => {
                Ok(Count::Exact(n.as_u64().unwrap_or_default()))
            }
            serde_json::Value::String(s) if s == "present" => Ok(Count::Present),
            _ => Err(serde::de::Error::custom(format!(
                "a contact count is a whole number of events or \"present\", not {v}"
            ))),
        }
    }
}

impl std::fmt::Display for Count {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Count::Exact(n) => write!(f, "{n}"),
            Count::Present => write!(f, "present"),
        }
    }
}

/// The expected outcome of a case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// `path` or `no-path`.
    pub verdict: Verdict,
    /// For `no-path`: the blocking manipulator and (part of) the reason.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_path: Option<NoPathExpect>,
    /// Events per contact class; a class not listed must show none (`{}`: no contacts).
    #[serde(default)]
    pub contacts: BTreeMap<String, Count>,
    /// At most this many plan steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<usize>,
    /// Per contact class, the smallest clearance validation may measure (metres).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub min_clearance: BTreeMap<String, f64>,
    /// The largest closure residual (metres); not applicable while the report has none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_closure_residual: Option<f64>,
}

/// A case file that was read and checked.
#[derive(Debug, Clone)]
pub struct Case {
    /// The case file's contents.
    pub file: CaseFile,
    /// The model path, resolved against the case file's folder.
    pub model_path: PathBuf,
}

/// A case file found by [`discover`]: its name, path, and the case or why it is broken.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Case name: the file name without `.json`.
    pub name: String,
    /// The case file.
    pub path: PathBuf,
    /// The case, or the message naming the file and what is wrong with it.
    pub case: Result<Case, String>,
}

/// Read one case file; the error names the file.
pub fn read_case(path: &Path) -> Result<Case, String> {
    let p = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{p}: cannot read: {e}"))?;
    let file: CaseFile =
        serde_json::from_str(&text).map_err(|e| format!("{p}: not a valid case file: {e}"))?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let model_path = dir.join(&file.model);
    if !model_path.is_file() {
        return Err(format!(
            "{p}: model '{}' not found (looked for {})",
            file.model,
            model_path.display()
        ));
    }
    for (what, v) in [("cell", file.plan.cell), ("margin", file.plan.margin)] {
        if let Some(x) = v
            && (!x.is_finite() || x < 0.0 || (what == "cell" && x == 0.0))
        {
            return Err(format!(
                "{p}: plan.{what} {x} is not a valid number of metres"
            ));
        }
    }
    if let Some(e) = &file.expect {
        for class in e.contacts.keys().chain(e.min_clearance.keys()) {
            if !known_class(class) {
                return Err(format!(
                    "{p}: unknown contact class '{class}' (known: {})",
                    class_list()
                ));
            }
        }
        match e.verdict {
            Verdict::Path if e.no_path.is_some() => {
                return Err(format!(
                    "{p}: expect.no_path is only for the verdict \"no-path\""
                ));
            }
            Verdict::NoPath if e.no_path.is_none() => {
                return Err(format!(
                    "{p}: the verdict \"no-path\" needs expect.no_path (manipulator and reason)"
                ));
            }
            Verdict::NoPath if !e.contacts.is_empty() || !e.min_clearance.is_empty() => {
                return Err(format!(
                    "{p}: a no-path case has nothing to validate: leave contacts and min_clearance empty"
                ));
            }
            _ => {}
        }
    }
    Ok(Case { file, model_path })
}

/// Find the case files: every `*.json` file of each folder in `paths` (not recursive) and
/// every file named directly, sorted by case name. A missing path or a duplicate case name
/// is an `Err` entry.
pub fn discover(paths: &[PathBuf]) -> Vec<Entry> {
    let mut files: Vec<(PathBuf, Option<String>)> = Vec::new();
    for p in paths {
        if p.is_dir() {
            match std::fs::read_dir(p) {
                Ok(rd) => {
                    for e in rd.flatten() {
                        let f = e.path();
                        if f.is_file() && f.extension().is_some_and(|x| x == "json") {
                            files.push((f, None));
                        }
                    }
                }
                Err(e) => files.push((
                    p.clone(),
                    Some(format!("{}: cannot list: {e}", p.display())),
                )),
            }
        } else if p.is_file() {
            files.push((p.clone(), None));
        } else {
            files.push((
                p.clone(),
                Some(format!(
                    "{}: no such case file or folder of case files",
                    p.display()
                )),
            ));
        }
    }
    let mut entries: Vec<Entry> = files
        .into_iter()
        .map(|(path, err)| {
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let case = match err {
                Some(e) => Err(e),
                None => read_case(&path),
            };
            Entry { name, path, case }
        })
        .collect();
    entries.sort_by(|a, b| a.name.cmp(&b.name).then(a.path.cmp(&b.path)));
    for i in 1..entries.len() {
        if entries[i].name == entries[i - 1].name {
            let other = entries[i - 1].path.display().to_string();
            let p = entries[i].path.display().to_string();
            entries[i].case = Err(format!(
                "{p}: case name '{}' is used twice (also {other})",
                entries[i].name
            ));
        }
    }
    entries
}

/// A shard of the suite: the `index`-th (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}' is not a shard: write I/N with 1 <= I <= N, e.g. 2/3");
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
    fn verdict(&self) -> Verdict {
        match self.plan.verdict {
            VerdictInfo::Path => Verdict::Path,
            VerdictInfo::NoPath { .. } => Verdict::NoPath,
        }
    }

    /// Events per class with at least one event.
    fn counts(&self) -> BTreeMap<String, u64> {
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
}

/// The plan with every timing figure zeroed (and no peak memory), so that plans of two runs
/// compare byte for byte.
pub fn without_timings(plan: &PlanFile) -> PlanFile {
    let mut p = plan.clone();
    let f = &mut p.figures;
    f.clearance_seconds = 0.0;
    f.offline_seconds = 0.0;
    f.realtime_seconds = 0.0;
    f.continuous_seconds = 0.0;
    f.peak_rss_bytes = None;
    for m in &mut f.manipulators {
        m.offline_seconds = 0.0;
        m.realtime_seconds = 0.0;
    }
    p
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), String> {
    let text = serde_json::to_string_pretty(v)
        .map_err(|e| format!("cannot encode {}: {e}", path.display()))?;
    std::fs::write(path, text + "\n").map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Write `<name>.plan.json` (timings zeroed) and `<name>.report.json` into `dir`.
fn write_outputs(dir: &Path, name: &str, obs: &Observed) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    write_json(
        &dir.join(format!("{name}.plan.json")),
        &without_timings(&obs.plan),
    )?;
    if let Some(r) = &obs.report {
        write_json(&dir.join(format!("{name}.report.json")), r)?;
    }
    Ok(())
}

/// Plan and validate one case.
fn observe(case: &Case, name: &str) -> Result<(crate::mjcf::LoadedModel, Observed), String> {
    let model = crate::mjcf::load(&case.model_path).map_err(|e| format!("{name}: {e}"))?;
    let opts = PlanOptions {
        cell: case.file.plan.cell,
        margin: case.file.plan.margin,
        max_memory: None,
    };
    let plan = plan(&model.scene, &opts, |_| {})
        .map_err(|e| format!("{name}: {}: {e}", case.model_path.display()))?;
    let report = match plan.verdict {
        VerdictInfo::Path => Some(
            validate(&model, &plan, &ValidateOptions::default())
                .map_err(|e| format!("{name}: validation: {e}"))?,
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
            result.outcome = Outcome::Broken(m.clone());
            return result;
        }
    };
    let (model, obs) = match observe(case, &format!("{}", entry.path.display())) {
        Ok(x) => x,
        Err(m) => {
            result.outcome = Outcome::Broken(m);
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
        msgs.push(e);
    }
    if !msgs.is_empty()
        && let Some(dir) = &opts.record_failures
    {
        let rrd = dir.join(format!("{}.rrd", entry.name));
        match write_outputs(dir, &entry.name, &obs).and_then(|()| {
            crate::record::save(&rrd, &model, &obs.plan, obs.report.as_ref())
                .map_err(|e| format!("cannot record {}: {e:#}", rrd.display()))
        }) {
            Ok(()) => result.recording = Some(rrd),
            Err(e) => msgs.push(e),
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
) -> Result<Vec<CaseResult>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs)
        .stack_size(16 << 20)
        .build()
        .map_err(|e| format!("cannot start {} worker threads: {e}", opts.jobs))?;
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

fn first_event(obs: &Observed, class: &str) -> String {
    obs.report
        .as_ref()
        .and_then(|r| r.classes.get(class))
        .and_then(|c| c.first.as_ref().map(|f| (f, c.worst.as_ref())))
        .map(|(f, w)| {
            format!(
                "; first at step {} ({} - {}), worst depth {:.4} m",
                f.step,
                f.geom1,
                f.geom2,
                w.map_or(f.depth, |w| w.depth)
            )
        })
        .unwrap_or_default()
}

/// What differs between the expectation and what the case produced (empty: it passes).
pub fn compare(expect: &Expect, obs: &Observed) -> Vec<String> {
    let mut out = Vec::new();
    match (&expect.verdict, &obs.plan.verdict) {
        (
            Verdict::Path,
            VerdictInfo::NoPath {
                reason,
                manipulator,
                ..
            },
        ) => {
            out.push(format!(
                "verdict: a path expected, now no path for manipulator '{manipulator}': {reason}"
            ));
            return out;
        }
        (Verdict::NoPath, VerdictInfo::Path) => {
            out.push(format!(
                "verdict: no path expected, now a path of {} steps",
                obs.plan.steps.len()
            ));
            return out;
        }
        (
            Verdict::NoPath,
            VerdictInfo::NoPath {
                reason,
                manipulator,
                ..
            },
        ) => {
            if let Some(np) = &expect.no_path {
                if &np.manipulator != manipulator {
                    out.push(format!(
                        "no-path manipulator: '{}' expected, now '{manipulator}'",
                        np.manipulator
                    ));
                }
                if !reason.contains(&np.reason) {
                    out.push(format!(
                        "no-path reason: expected to contain \"{}\", now \"{reason}\"",
                        np.reason
                    ));
                }
            }
            return out;
        }
        (Verdict::Path, VerdictInfo::Path) => {}
    }
    let counts = obs.counts();
    for class in CLASSES.map(|c| c.name()) {
        let now = counts.get(class).copied().unwrap_or(0);
        match expect.contacts.get(class) {
            Some(Count::Exact(n)) if *n != now => out.push(format!(
                "{class}: {n} events expected, now {now}{}",
                first_event(obs, class)
            )),
            Some(Count::Present) if now == 0 => out.push(format!(
                "{class}: events expected (a known collision), now none"
            )),
            None if now > 0 => out.push(format!(
                "{class}: no events expected, now {now}{}",
                first_event(obs, class)
            )),
            _ => {}
        }
    }
    if let Some(m) = expect.max_steps
        && obs.plan.steps.len() > m
    {
        out.push(format!(
            "steps: at most {m} expected, now {}",
            obs.plan.steps.len()
        ));
    }
    let report = obs.report.as_ref();
    for (class, bound) in &expect.min_clearance {
        match report.and_then(|r| r.min_clearance.get(class)) {
            None => out.push(format!(
                "min clearance {class}: at least {bound} m expected, now not measured"
            )),
            Some(c) if c.distance < *bound => out.push(format!(
                "min clearance {class}: at least {bound} m expected, now {:.4} m at step {} ({} - {})",
                c.distance, c.step, c.geom1, c.geom2
            )),
            _ => {}
        }
    }
    if let (Some(bound), Some(r)) = (
        expect.max_closure_residual,
        report.and_then(|r| r.closure_residual),
    ) && r > bound
    {
        out.push(format!(
            "closure residual: at most {bound} m expected, now {r:.6} m"
        ));
    }
    out
}

/// Round down to 0.1 mm (a clearance bound that the measured value meets).
fn floor_mm10(x: f64) -> f64 {
    let y = (x * 1e4).floor() / 1e4;
    if y > x { y - 1e-4 } else { y }
}

/// The expectation rewritten from what the case produced. Bounds the result still meets are
/// kept as written (they may be loose on purpose); others are set to the measured value.
/// `"present"` stays `"present"` while the class shows events; counts become exact.
pub fn blessed(old: Option<&Expect>, obs: &Observed) -> Expect {
    let verdict = obs.verdict();
    let no_path = match &obs.plan.verdict {
        VerdictInfo::Path => None,
        VerdictInfo::NoPath {
            reason,
            manipulator,
            ..
        } => {
            let keep = old
                .and_then(|o| o.no_path.as_ref())
                .filter(|np| reason.contains(&np.reason))
                .map(|np| np.reason.clone());
            Some(NoPathExpect {
                manipulator: manipulator.clone(),
                reason: keep.unwrap_or_else(|| reason.clone()),
            })
        }
    };
    let contacts = obs
        .counts()
        .into_iter()
        .map(|(k, n)| {
            let c = match old.and_then(|o| o.contacts.get(&k)) {
                Some(Count::Present) => Count::Present,
                _ => Count::Exact(n),
            };
            (k, c)
        })
        .collect();
    let steps = obs.plan.steps.len();
    // Bounds of an old no-path expectation do not apply to a path: start afresh.
    let old_bounds = old.filter(|o| o.verdict == Verdict::Path);
    let (max_steps, min_clearance, max_closure_residual) = match (&obs.report, old_bounds) {
        (None, _) => (None, BTreeMap::new(), None),
        (Some(r), None) => (
            Some(steps),
            r.min_clearance
                .get("arm-obstacle")
                .map(|c| ("arm-obstacle".to_string(), floor_mm10(c.distance)))
                .into_iter()
                .collect(),
            None,
        ),
        (Some(r), Some(o)) => {
            let max_steps = match o.max_steps {
                Some(m) if steps <= m => Some(m),
                Some(_) => Some(steps),
                None => None,
            };
            let min_clearance = o
                .min_clearance
                .iter()
                .filter_map(|(k, b)| {
                    r.min_clearance.get(k).map(|c| {
                        let v = if c.distance >= *b {
                            *b
                        } else {
                            floor_mm10(c.distance)
                        };
                        (k.clone(), v)
                    })
                })
                .collect();
            let closure = match (o.max_closure_residual, r.closure_residual) {
                (Some(b), Some(now)) if now > b => Some(now),
                (b, _) => b,
            };
            (max_steps, min_clearance, closure)
        }
    };
    Expect {
        verdict,
        no_path,
        contacts,
        max_steps,
        min_clearance,
        max_closure_residual,
    }
}

/// The expectation as `key: value` pairs in the file's order, for the diff [`bless`] prints.
fn flatten(e: Option<&Expect>) -> Vec<(String, String)> {
    let mut m = Vec::new();
    let Some(e) = e else { return m };
    m.push(("verdict".into(), e.verdict.name().into()));
    if let Some(np) = &e.no_path {
        m.push(("no_path.manipulator".into(), np.manipulator.clone()));
        m.push(("no_path.reason".into(), format!("\"{}\"", np.reason)));
    }
    for (k, c) in &e.contacts {
        m.push((format!("contacts.{k}"), c.to_string()));
    }
    if let Some(s) = e.max_steps {
        m.push(("max_steps".into(), s.to_string()));
    }
    for (k, v) in &e.min_clearance {
        m.push((format!("min_clearance.{k}"), v.to_string()));
    }
    if let Some(v) = e.max_closure_residual {
        m.push(("max_closure_residual".into(), v.to_string()));
    }
    m
}

/// Lines `key: old -> new` for every difference between two expectations (keys of the new
/// one in its order, then keys only the old one has).
pub fn diff(old: Option<&Expect>, new: Option<&Expect>) -> Vec<String> {
    let (a, b) = (flatten(old), flatten(new));
    let get =
        |v: &[(String, String)], k: &str| v.iter().find(|(x, _)| x == k).map(|(_, y)| y.clone());
    let mut keys: Vec<String> = b.iter().map(|(k, _)| k.clone()).collect();
    keys.extend(
        a.iter()
            .map(|(k, _)| k.clone())
            .filter(|k| get(&b, k).is_none()),
    );
    keys.into_iter()
        .filter_map(|k| match (get(&a, &k), get(&b, &k)) {
            (Some(x), Some(y)) if x == y => None,
            (x, y) => Some(format!(
                "{k}: {} -> {}",
                x.as_deref().unwrap_or("(none)"),
                y.as_deref().unwrap_or("(none)")
            )),
        })
        .collect()
}

/// Rewrite the expectation of every case that ran from its result. Returns, per rewritten
/// case, its name, file and the changes (`key: old -> new`); unchanged files are not
/// touched. Broken cases are skipped.
pub fn bless(
    entries: &[Entry],
    results: &[CaseResult],
) -> Result<Vec<(String, PathBuf, Vec<String>)>, String> {
    let mut changed = Vec::new();
    for (e, r) in entries.iter().zip(results) {
        let (Ok(case), Some(obs)) = (&e.case, &r.observed) else {
            continue;
        };
        let new = blessed(case.file.expect.as_ref(), obs);
        if case.file.expect.as_ref() == Some(&new) {
            continue;
        }
        let lines = diff(case.file.expect.as_ref(), Some(&new));
        let mut file = case.file.clone();
        file.expect = Some(new);
        write_json(&e.path, &file)?;
        changed.push((e.name.clone(), e.path.clone(), lines));
    }
    Ok(changed)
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

/// Escape text for XML attributes and content; characters XML 1.0 forbids become U+FFFD.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\t' | '\n' | '\r' => o.push(ch),
            c if (c as u32) < 0x20 || c == '\u{FFFE}' || c == '\u{FFFF}' => o.push('\u{FFFD}'),
            c => o.push(c),
        }
    }
    o
}

/// JUnit XML for the results: one `<testcase>` per case (`<failure>` with what changed and
/// the recording, `<error>` for a broken case), the summary in `<system-out>`.
pub fn junit(suite: &str, results: &[CaseResult]) -> String {
    let (_, failed, broken) = tally(results);
    let total: f64 = results.iter().map(|r| r.seconds).sum();
    let suite = xml_escape(suite);
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<testsuites name=\"{suite}\" tests=\"{}\" failures=\"{failed}\" errors=\"{broken}\" time=\"{total:.3}\">\n",
        results.len()
    ));
    s.push_str(&format!(
        "  <testsuite name=\"{suite}\" tests=\"{}\" failures=\"{failed}\" errors=\"{broken}\" skipped=\"0\" time=\"{total:.3}\">\n",
        results.len()
    ));
    for r in results {
        s.push_str(&format!(
            "    <testcase name=\"{}\" classname=\"bfa.check\" file=\"{}\" time=\"{:.3}\">\n",
            xml_escape(&r.name),
            xml_escape(&r.path.display().to_string()),
            r.seconds
        ));
        match &r.outcome {
            Outcome::Pass => {}
            Outcome::Fail(msgs) => {
                let mut body = msgs.join("\n");
                if let Some(rec) = &r.recording {
                    body.push_str(&format!("\nrecording: {}", rec.display()));
                }
                s.push_str(&format!(
                    "      <failure message=\"{}\" type=\"regression\">{}</failure>\n",
                    xml_escape(&msgs.join("; ")),
                    xml_escape(&body)
                ));
            }
            Outcome::Broken(m) => s.push_str(&format!(
                "      <error message=\"{}\" type=\"broken case\">{}</error>\n",
                xml_escape(m),
                xml_escape(m)
            )),
        }
        if let Some(o) = &r.observed {
            s.push_str(&format!(
                "      <system-out>{}</system-out>\n",
                xml_escape(&o.summary())
            ));
        }
        s.push_str("    </testcase>\n");
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 2, count: 3 }));
        for bad in ["0/3", "4/3", "1/0", "x", "1/", "/3", "-1/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let entries: Vec<Entry> = (0..10)
            .map(|k| Entry {
                name: format!("c{k}"),
                path: PathBuf::from(format!("c{k}.json")),
                case: Err(String::new()),
            })
            .collect();
        let mut seen: Vec<String> = (1..=3)
            .flat_map(|i| select_shard(entries.clone(), Shard { index: i, count: 3 }))
            .map(|e| e.name)
            .collect();
        seen.sort();
        let mut all: Vec<String> = entries.into_iter().map(|e| e.name).collect();
        all.sort();
        assert_eq!(seen, all);
    }

    #[test]
    fn xml_is_escaped() {
        assert_eq!(
            xml_escape("a<b & \"c\" 'd'>\u{1}"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;\u{FFFD}"
        );
    }

    #[test]
    fn counts_read_numbers_and_present() {
        let e: Expect = serde_json::from_str(
            r#"{"verdict":"path","contacts":{"self":3,"inter-manipulator":"present"}}"#,
        )
        .unwrap();
        assert_eq!(e.contacts["self"], Count::Exact(3));
        assert_eq!(e.contacts["inter-manipulator"], Count::Present);
        assert!(
            serde_json::from_str::<Expect>(r#"{"verdict":"path","contacts":{"self":"some"}}"#)
                .is_err()
        );
        assert!(serde_json::from_str::<Expect>(r#"{"verdict":"path","colour":1}"#).is_err());
    }

    #[test]
    fn clearance_bounds_round_down() {
        for x in [0.0664, 0.06639999, -0.0200, 0.7759, 1.0] {
            let y = floor_mm10(x);
            assert!(y <= x && x - y < 1.0001e-4, "{x} -> {y}");
        }
    }
}
