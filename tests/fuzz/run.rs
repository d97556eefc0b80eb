//! The campaign: the set-up of the bases, the cases in parallel (each from its own seeded
//! generator, so a case replays alone and the outcome is the same for any job count), the
//! invariants on every run, and the failure message.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use super::base::{self, Base, Expected, MODELS, Replay};
use super::child::{self, Run};
use super::num::Rng;
use super::{json, xml};

/// Resident memory at which a run is killed (and fails): `plan` gets `--max-memory 512M`,
/// the others have no large tables.
const MAX_RSS_KB: u64 = 3 << 20;

pub struct Config {
    pub seed: u64,
    pub cases: u64,
    /// Only this case (a replay).
    pub only: Option<u64>,
    pub timeout: Duration,
    pub jobs: usize,
    /// Where the bases and the failing cases' inputs stay.
    pub keep: PathBuf,
}

/// A whole number from the environment (decimal, or hex with 0x).
fn env_u64(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let v = v.trim();
    let n = match v.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16),
        None => v.parse(),
    };
    Some(n.unwrap_or_else(|_| panic!("{name}={v} is not a whole number")))
}

impl Config {
    pub fn from_env() -> Config {
        let seed = env_u64("BFA_FUZZ_SEED").unwrap_or(super::SEED);
        Config {
            seed,
            cases: env_u64("BFA_FUZZ_CASES").unwrap_or(super::CASES),
            only: env_u64("BFA_FUZZ_CASE"),
            timeout: Duration::from_secs(env_u64("BFA_FUZZ_TIMEOUT").unwrap_or(20)),
            jobs: env_u64("BFA_FUZZ_JOBS").unwrap_or(2).max(1) as usize,
            keep: Path::new(env!("CARGO_TARGET_TMPDIR"))
                .join("fuzz")
                .join(format!("seed-{seed}")),
        }
    }
}

/// One broken invariant.
pub struct Failure {
    pub case: u64,
    pub class: String,
    pub detail: String,
    /// Mutations of the case (the failure message shows each class's simplest case).
    pub mutations: usize,
}

/// A run's end for the statistics: the exit code, or -1 (killed, signal).
struct Seen {
    cmd: &'static str,
    code: i32,
    secs: f64,
}

/// One case being run.
struct Case<'a> {
    cfg: &'a Config,
    i: u64,
    dir: PathBuf,
    what: String,
    mutations: Vec<String>,
    changed: Vec<String>,
    failures: Vec<Failure>,
    seen: Vec<Seen>,
    /// The runs so far, with their command.
    ran: Vec<(Run, &'static str)>,
    /// The base's quaternion addresses.
    quats: &'a [usize],
    hung: bool,
}

/// The first panic location in `stderr` (`src/x.rs:12`), for the class of a panic.
fn panic_at(stderr: &str) -> String {
    let Some(k) = stderr.find("panicked at ") else {
        return "(no location)".into();
    };
    let loc = stderr[k + 12..].split_whitespace().next().unwrap_or("");
    let loc = loc.trim_end_matches(':');
    loc.rsplit_once(':').map_or(loc, |(a, _)| a).to_string()
}

/// The invariant a run breaks, as a class name, if any.
fn violation(cmd: &str, r: &Run, allowed: &[i32], limit: Duration) -> Option<String> {
    let code = r.code();
    Some(if r.timed_out {
        format!("{cmd}: hang (killed after {} s)", limit.as_secs())
    } else if r.over_memory.is_some() {
        format!("{cmd}: over {} MiB of memory", MAX_RSS_KB >> 10)
    } else if let Some(s) = r.signal {
        format!("{cmd}: ended by signal {s}")
    } else if code == 101 || r.stderr.contains("panicked at") {
        format!("{cmd}: panic at {}", panic_at(&r.stderr))
    } else if !allowed.contains(&code) {
        format!("{cmd}: exit {code}, not documented for {cmd}")
    } else if code == 2 && !r.stderr.contains("error") {
        format!("{cmd}: exit 2 without a message")
    } else {
        return None;
    })
}

impl Case<'_> {
    /// Run `bfa args`, check the common invariants; `None` once a run of this case hung (the
    /// rest is skipped: a hang is already a failure, and each would cost the whole limit).
    fn exec(&mut self, cmd: &'static str, args: Vec<String>, allowed: &[i32]) -> Option<Run> {
        if self.hung {
            return None;
        }
        let tag = format!("{}-{cmd}", self.seen.len());
        let r = child::run(&self.dir, &tag, &args, self.cfg.timeout, MAX_RSS_KB);
        self.seen.push(Seen {
            cmd,
            code: r.code(),
            secs: r.secs,
        });
        self.hung = r.timed_out;
        self.ran.push((r.clone(), cmd));
        if let Some(class) = violation(cmd, &r, allowed, self.cfg.timeout) {
            self.fail(class, &r, "");
        }
        Some(r)
    }

    fn fail(&mut self, class: String, r: &Run, note: &str) {
        let end = match (r.code, r.signal) {
            _ if r.timed_out => "killed at the time limit".to_string(),
            _ if r.over_memory.is_some() => format!("killed at {:?} kB", r.over_memory),
            (Some(c), _) => format!("exit {c}"),
            (None, s) => format!("signal {s:?}"),
        };
        let mut d = format!(
            "case {} (seed {}): {}\n  mutations:\n",
            self.i, self.cfg.seed, self.what
        );
        for m in &self.mutations {
            d += &format!("    - {m}\n");
        }
        if !self.changed.is_empty() {
            d += "  changed model lines:\n";
            for l in &self.changed {
                d += &format!("    | {l}\n");
            }
        }
        d += &format!(
            "  command: {}\n  end: {end} after {:.2} s\n",
            r.line, r.secs
        );
        if !note.is_empty() {
            d += &format!("  why: {note}\n");
        }
        d += "  stderr:\n";
        let lines = r
            .stderr
            .lines()
            .take_while(|l| !l.starts_with("stack backtrace"));
        for l in lines.filter(|l| !l.is_empty()).take(6) {
            d += &format!("    > {}\n", &l[..l.floor_char_boundary(300)]);
        }
        d += &format!("  inputs kept in {}\n", self.dir.display());
        self.failures.push(Failure {
            case: self.i,
            class,
            detail: d,
            mutations: self.mutations.len(),
        });
    }

    /// `record --save` of `plan` on `model`; a failed record leaves no .rrd.
    fn record(&mut self, model: &Path, plan: &Path) {
        let rrd = self.dir.join("record.rrd");
        let args = vec!["record".into(), s(model), s(plan), "--save".into(), s(&rrd)];
        if let Some(r) = self.exec("record", args, &[0, 2])
            && matches!(r.code, Some(c) if c != 0)
            && rrd.exists()
        {
            self.fail("record: failed and left an .rrd behind".into(), &r, "");
        }
    }

    /// `validate model plan` (one thread; the report is the same for any count).
    fn validate(&mut self, model: &Path, plan: &Path) -> Option<Run> {
        let args = vec![
            "validate".into(),
            s(model),
            s(plan),
            "--threads".into(),
            "1".into(),
        ];
        self.exec("validate", args, &[0, 1, 2])
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// 1 mutation (60%), 2 (25%) or 3.
fn how_many(rng: &mut Rng) -> usize {
    match rng.below(100) {
        0..60 => 1,
        60..85 => 2,
        _ => 3,
    }
}

/// A mutated model: inspect, plan, validate and record the re-stamped base plan, validate its
/// own plan.
fn model_case(c: &mut Case, b: &Base, rng: &mut Rng) {
    let mut text = b.xml.clone();
    let mut flagged = Vec::new();
    for _ in 0..how_many(rng) {
        let ch = xml::mutate(&mut text, rng);
        if ch.nonfinite_geometry {
            flagged.push(ch.written);
        }
        c.mutations.push(ch.what);
    }
    // Only while the final text still holds it (a later mutation may have removed it: case
    // 6013 of seed 20 sized an obstacle 5e153, then removed the obstacle).
    let nonfinite = flagged.iter().any(|w| text.contains(w.as_str()));
    c.changed = xml::changed_lines(&b.xml, &text, 8);
    let model = c.dir.join(format!("{}.xml", b.name));
    std::fs::write(&model, &text).unwrap();
    let mut plan = b.plan.clone();
    base::restamp(&mut plan, &b.sha, &base::sha256(&text));
    let plan_path = c.dir.join("base.plan.json");
    std::fs::write(&plan_path, serde_json::to_string_pretty(&plan).unwrap()).unwrap();
    let never_clear = |c: &mut Case, r: Option<Run>, cmd: &str| {
        if let Some(r) = r.filter(|r| nonfinite && r.code == Some(0)) {
            let why = "a non-finite number (or a length beyond 1e6 m) in the geometry, yet \
                       exit 0 (clear)";
            c.fail(format!("{cmd}: clear on a non-finite geometry"), &r, why);
        }
    };
    let r = c.exec("inspect", vec!["inspect".into(), s(&model)], &[0, 1, 2]);
    never_clear(c, r, "inspect");
    let own = c.dir.join("own.plan.json");
    let args = ["plan", &s(&model), "--out", &s(&own), "--threads", "1"];
    let mut args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    args.extend(["--max-memory", "512M", "--quiet"].map(String::from));
    let planned = c
        .exec("plan", args, &[0, 2, 3, 4])
        .is_some_and(|r| r.code == Some(0));
    let r = c.validate(&model, &plan_path);
    never_clear(c, r, "validate");
    c.record(&model, &plan_path);
    if planned && own.exists() {
        let r = c.validate(&model, &own);
        never_clear(c, r, "validate");
    }
}

/// A mutated plan's steps (qpos), when the file reads as a plan at all.
type Steps = Option<Vec<Vec<f64>>>;

/// `validate` of `plan` on `model`: where the plan still holds a configuration or a motion
/// that replayed with contacts, the report shows contacts of the same classes at that step
/// (exit 0 there is a false clear; exit 1 without them, a false clear of part of the plan).
fn validate_against(c: &mut Case, model: &Path, plan: &Path, rep: Option<&Replay>, steps: &Steps) {
    let report = plan.with_extension("report.json");
    let args = vec![
        "validate".into(),
        s(model),
        s(plan),
        "--report".into(),
        s(&report),
        "--threads".into(),
        "1".into(),
    ];
    let Some(r) = c.exec("validate", args, &[0, 1, 2]) else {
        return;
    };
    let (Some(rep), Some(q)) = (rep, steps) else {
        return;
    };
    if !matches!(r.code, Some(0 | 1)) {
        return;
    }
    let expected = rep.expected(q, c.quats);
    let Some(first) = expected.first() else {
        return;
    };
    if r.code == Some(0) {
        return c.fail("validate: false clear".into(), &r, &first.why);
    }
    let text = std::fs::read_to_string(&report).unwrap_or_default();
    let Ok(got) = serde_json::from_str::<serde_json::Value>(&text) else {
        return c.fail("validate: exit 1 without a readable report".into(), &r, "");
    };
    if got["events_truncated"].as_bool() != Some(false) {
        return;
    }
    let events = got["events"].as_array().cloned().unwrap_or_default();
    let shown = |e: &Expected| {
        events.iter().any(|v| {
            v["step"].as_u64() == Some(e.step as u64) && v["class"].as_str() == Some(&e.class)
        })
    };
    if let Some(e) = expected.iter().find(|e| !shown(e)) {
        let why = format!("no {} contact at step {}, yet {}", e.class, e.step, e.why);
        c.fail(
            "validate: contacts hidden (a false clear of a class)".into(),
            &r,
            &why,
        );
    }
}

/// A plan with a quaternion scaled far from unit length (or zero) is bad input for every
/// reader (`validate`, `record`): exit 2, never a silent normalisation.
fn non_unit_rejected(c: &mut Case, steps: &Steps) {
    let Some(q) = steps else { return };
    let Some((u, a, norm)) = base::non_unit_quaternion(q, c.quats) else {
        return;
    };
    let late: Vec<(Run, &str)> = c
        .ran
        .iter()
        .filter(|(r, cmd)| matches!(*cmd, "validate" | "record") && matches!(r.code, Some(0 | 1)))
        .cloned()
        .collect();
    let mut done: Vec<&str> = Vec::new();
    for (r, cmd) in late {
        if done.contains(&cmd) {
            continue;
        }
        done.push(cmd);
        let why = format!(
            "the quaternion at step {u}, qpos[{a}..{}] has norm {norm:e}",
            a + 4
        );
        c.fail(format!("{cmd}: a non-unit quaternion accepted"), &r, &why);
    }
}

/// A mutated plan: validate against the base model and the spiked one, record.
fn plan_case(c: &mut Case, b: &Base, rng: &mut Rng) {
    let mut m = json::Mutated::new(b.plan.clone());
    for _ in 0..how_many(rng) {
        let what = json::mutate(&mut m, &b.quats, rng);
        c.mutations.push(what);
    }
    let text = m.text();
    let plan = c.dir.join("plan.json");
    std::fs::write(&plan, &text).unwrap();
    let steps: Steps = serde_json::from_str::<bfa::planfile::PlanFile>(&text)
        .ok()
        .map(|p| p.steps.into_iter().map(|s| s.qpos).collect());
    validate_against(c, &b.model, &plan, b.replay.as_ref(), &steps);
    if let Some(sp) = &b.spiked {
        base::restamp(&mut m.value, &b.sha, &sp.sha);
        let spiked = c.dir.join("plan.spiked.json");
        std::fs::write(&spiked, m.text()).unwrap();
        validate_against(c, &sp.model, &spiked, Some(&sp.replay), &steps);
    }
    c.record(&b.model, &plan);
    non_unit_rejected(c, &steps);
}

/// Case `i`: its own generator picks plan or model, the base and the mutations.
fn run_case(cfg: &Config, bases: &[Base], i: u64) -> (Vec<Failure>, Vec<Seen>) {
    let mut rng = Rng::for_case(cfg.seed, i);
    let on_plan = rng.chance(0.5);
    let b = if on_plan {
        rng.pick(bases)
    } else {
        let total: usize = MODELS.iter().map(|m| m.1).sum();
        let mut k = rng.below(total);
        let mut j = 0;
        while k >= MODELS[j].1 {
            k -= MODELS[j].1;
            j += 1;
        }
        &bases[j]
    };
    let dir = cfg.keep.join(format!("case-{i}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = Case {
        cfg,
        i,
        dir,
        what: format!("{} of {}", if on_plan { "plan" } else { "model" }, b.name),
        mutations: Vec::new(),
        changed: Vec::new(),
        failures: Vec::new(),
        seen: Vec::new(),
        ran: Vec::new(),
        quats: &b.quats,
        hung: false,
    };
    if on_plan {
        plan_case(&mut c, b, &mut rng);
    } else {
        model_case(&mut c, b, &mut rng);
    }
    if c.failures.is_empty() {
        let _ = std::fs::remove_dir_all(&c.dir);
    }
    (c.failures, c.seen)
}

/// What a campaign found.
pub struct Outcome {
    pub failures: Vec<Failure>,
    pub summary: String,
}

/// Run the campaign of `cfg`.
pub fn campaign(cfg: &Config) -> Outcome {
    let t0 = Instant::now();
    let bases_dir = cfg.keep.join("bases");
    std::fs::create_dir_all(&bases_dir).unwrap();
    let bases: Vec<Base> = std::thread::scope(|s| {
        let hs: Vec<_> = MODELS
            .iter()
            .map(|(name, _)| s.spawn(|| base::make(&bases_dir, name)))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let setup = t0.elapsed().as_secs_f64();
    let cases: Vec<u64> = match cfg.only {
        Some(k) => vec![k],
        None => (0..cfg.cases).collect(),
    };
    let next = AtomicUsize::new(0);
    let done = Mutex::new((Vec::new(), Vec::new()));
    std::thread::scope(|s| {
        for _ in 0..cfg.jobs {
            s.spawn(|| {
                while let Some(&i) = cases.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let (f, seen) = run_case(cfg, &bases, i);
                    let mut d = done.lock().unwrap();
                    d.0.extend(f);
                    d.1.extend(seen);
                }
            });
        }
    });
    let (mut failures, seen) = done.into_inner().unwrap();
    failures.sort_by_key(|f| f.case);
    let mut summary = summary(cfg, cases.len(), &seen, setup, t0.elapsed().as_secs_f64());
    summary += &tally(&failures);
    Outcome { failures, summary }
}

/// Cases, runs per command and their exit codes, the slowest run, times.
fn summary(cfg: &Config, cases: usize, seen: &[Seen], setup: f64, total: f64) -> String {
    let mut per: BTreeMap<&str, BTreeMap<i32, usize>> = BTreeMap::new();
    let mut slow: BTreeMap<&str, f64> = BTreeMap::new();
    for r in seen {
        *per.entry(r.cmd).or_default().entry(r.code).or_default() += 1;
        let m = slow.entry(r.cmd).or_default();
        *m = m.max(r.secs);
    }
    let mut out = format!(
        "fuzz: seed {}, {cases} cases, {} runs in {total:.1} s (set-up {setup:.1} s, {} jobs)\n",
        cfg.seed,
        seen.len(),
        cfg.jobs
    );
    for (cmd, codes) in &per {
        let codes: Vec<String> = codes
            .iter()
            .map(|(c, n)| format!("exit {c}: {n}"))
            .collect();
        out += &format!(
            "  {cmd:9} {} (slowest {:.2} s)\n",
            codes.join(", "),
            slow[cmd]
        );
    }
    out
}

/// The broken invariants by kind: panics, hangs, signals, false clears, the rest.
fn tally(failures: &[Failure]) -> String {
    // (kind, the class names that are of it)
    let kinds: [(&str, &[&str]); 4] = [
        ("panics", &[": panic at"]),
        ("hangs", &[": hang"]),
        ("signals", &["ended by signal"]),
        ("false clears", &["false clear", "clear on"]),
    ];
    let of = |marks: &[&str]| {
        failures
            .iter()
            .filter(|f| marks.iter().any(|m| f.class.contains(m)))
            .count()
    };
    let mut out = String::from("  broken invariants:");
    let mut known = 0;
    for (name, marks) in kinds {
        let n = of(marks);
        known += n;
        out += &format!(" {n} {name},");
    }
    out + &format!(" {} other\n", failures.len() - known)
}

impl Outcome {
    /// The failure message: per class, how many cases and the first one in full; how to
    /// replay. Every failure in full goes to `failures.txt` beside the kept inputs.
    pub fn message(&self, cfg: &Config) -> String {
        let mut classes: BTreeMap<&str, Vec<&Failure>> = BTreeMap::new();
        for f in &self.failures {
            classes.entry(&f.class).or_default().push(f);
        }
        let all: String = self
            .failures
            .iter()
            .map(|f| format!("[{}]\n{}\n", f.class, f.detail))
            .collect();
        let file = cfg.keep.join("failures.txt");
        let _ = std::fs::write(&file, all);
        let mut out = format!(
            "{}{} broken invariants in {} classes (seed {}; all of them in {}):\n",
            self.summary,
            self.failures.len(),
            classes.len(),
            cfg.seed,
            file.display()
        );
        for (class, fs) in &classes {
            let simplest = fs.iter().min_by_key(|f| (f.mutations, f.case)).unwrap();
            out += &format!("\n== {class}: {} cases\n{}", fs.len(), simplest.detail);
        }
        let first = self.failures[0].case;
        out += &format!(
            "\nreplay one case: BFA_FUZZ_SEED={} BFA_FUZZ_CASE={first} cargo test --release fuzz::mutated -- --nocapture\n",
            cfg.seed
        );
        out
    }
}

#[test]
fn a_panic_a_kill_and_an_undocumented_code_break_the_invariants() {
    let r = Run {
        line: "bfa validate m p".into(),
        code: Some(101),
        signal: None,
        timed_out: false,
        over_memory: None,
        secs: 0.1,
        stderr: "\nthread 'main' (7) panicked at src/harness/classify.rs:77:33:\nno".into(),
    };
    let limit = Duration::from_secs(20);
    let v = |r: &Run| violation("validate", r, &[0, 1, 2], limit);
    assert_eq!(
        v(&r).unwrap(),
        "validate: panic at src/harness/classify.rs:77"
    );
    let ok = Run {
        code: Some(2),
        stderr: "error: m: bad".into(),
        ..r.clone()
    };
    assert_eq!(v(&ok), None);
    let silent = Run {
        stderr: String::new(),
        ..ok.clone()
    };
    assert_eq!(v(&silent).unwrap(), "validate: exit 2 without a message");
    let three = Run {
        code: Some(3),
        ..ok.clone()
    };
    assert!(v(&three).unwrap().contains("exit 3, not documented"));
    let hung = Run {
        code: None,
        timed_out: true,
        ..ok
    };
    assert_eq!(v(&hung).unwrap(), "validate: hang (killed after 20 s)");
}
