//! Expectations against results: [`compare`] (what changed, one human line each), [`blessed`]
//! and [`bless`] (rewrite the expectation from the result), [`diff`] (what blessing changed).

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::CheckError;
use super::case::{CLASSES, Count, Entry, Expect, NoPathExpect, Verdict};
use super::runner::{CaseResult, Observed, write_json};
use crate::planfile::VerdictInfo;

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
    let violations = obs.range_violations();
    let allowed = expect.joint_range_violations.unwrap_or(0);
    if violations != allowed {
        out.push(format!(
            "joint ranges: {allowed} violations expected, now {violations}"
        ));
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
    let violations = obs.range_violations();
    Expect {
        verdict,
        no_path,
        contacts,
        max_steps,
        min_clearance,
        max_closure_residual,
        joint_range_violations: (violations > 0).then_some(violations),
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
    if let Some(v) = e.joint_range_violations {
        m.push(("joint_range_violations".into(), v.to_string()));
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
) -> Result<Vec<(String, PathBuf, Vec<String>)>, CheckError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clearance_bounds_round_down() {
        for x in [0.0664, 0.06639999, -0.0200, 0.7759, 1.0] {
            let y = floor_mm10(x);
            assert!(y <= x && x - y < 1.0001e-4, "{x} -> {y}");
        }
    }
}
