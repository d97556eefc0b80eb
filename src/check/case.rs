//! The case format: the serde types of a case file, [`read_case`] (which checks one), and
//! [`discover`] (which finds the case files of folders).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::CheckError;
use crate::harness::Class;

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

pub(super) fn class_list() -> String {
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
    /// Plan looking at the obstacles only, as `bfa plan --allow-arm-contacts`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub allow_arm_contacts: bool,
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
    pub(super) fn name(self) -> &'static str {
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
    /// Steps at which a limited joint is outside its range (exactly; absent = none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_range_violations: Option<usize>,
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
#[derive(Debug)]
pub struct Entry {
    /// Case name: the file name without `.json`.
    pub name: String,
    /// The case file.
    pub path: PathBuf,
    /// The case, or what is wrong with the file (the message names it).
    pub case: Result<Case, CheckError>,
}

/// Read one case file; the error names the file.
pub fn read_case(path: &Path) -> Result<Case, CheckError> {
    let at = || path.to_path_buf();
    let text =
        std::fs::read_to_string(path).map_err(|error| CheckError::Read { path: at(), error })?;
    let file: CaseFile =
        serde_json::from_str(&text).map_err(|error| CheckError::Parse { path: at(), error })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let model_path = dir.join(&file.model);
    if !model_path.is_file() {
        return Err(CheckError::ModelNotFound {
            path: at(),
            model: file.model.clone(),
            looked: model_path,
        });
    }
    for (what, v) in [("cell", file.plan.cell), ("margin", file.plan.margin)] {
        if let Some(x) = v
            && (!x.is_finite() || x < 0.0 || (what == "cell" && x == 0.0))
        {
            return Err(CheckError::BadSetting {
                path: at(),
                what,
                value: x,
            });
        }
    }
    if let Some(e) = &file.expect {
        for class in e.contacts.keys().chain(e.min_clearance.keys()) {
            if !known_class(class) {
                return Err(CheckError::UnknownClass {
                    path: at(),
                    class: class.clone(),
                });
            }
        }
        match e.verdict {
            Verdict::Path if e.no_path.is_some() => {
                return Err(CheckError::NoPathForPath { path: at() });
            }
            Verdict::NoPath if e.no_path.is_none() => {
                return Err(CheckError::NoPathMissing { path: at() });
            }
            Verdict::NoPath if !e.contacts.is_empty() || !e.min_clearance.is_empty() => {
                return Err(CheckError::NoPathBounds { path: at() });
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
    let mut files: Vec<(PathBuf, Option<CheckError>)> = Vec::new();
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
                Err(error) => files.push((
                    p.clone(),
                    Some(CheckError::List {
                        path: p.clone(),
                        error,
                    }),
                )),
            }
        } else if p.is_file() {
            files.push((p.clone(), None));
        } else {
            files.push((p.clone(), Some(CheckError::NotFound { path: p.clone() })));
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
            entries[i].case = Err(CheckError::DuplicateName {
                path: entries[i].path.clone(),
                name: entries[i].name.clone(),
                other: entries[i - 1].path.clone(),
            });
        }
    }
    entries
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn broken_case_messages_name_the_file() {
        let dir = std::env::temp_dir().join(format!("bfa-check-case-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("c.json");
        let p = f.display().to_string();
        std::fs::write(&f, r#"{"model":"nowhere.xml"}"#).unwrap();
        assert_eq!(
            read_case(&f).unwrap_err().to_string(),
            format!(
                "{p}: model 'nowhere.xml' not found (looked for {})",
                dir.join("nowhere.xml").display()
            )
        );
        std::fs::write(dir.join("m.xml"), "").unwrap();
        std::fs::write(&f, r#"{"model":"m.xml","plan":{"cell":0}}"#).unwrap();
        assert_eq!(
            read_case(&f).unwrap_err().to_string(),
            format!("{p}: plan.cell 0 is not a valid number of metres")
        );
        std::fs::write(
            &f,
            r#"{"model":"m.xml","expect":{"verdict":"path","contacts":{"rubbing":1}}}"#,
        )
        .unwrap();
        assert_eq!(
            read_case(&f).unwrap_err().to_string(),
            format!(
                "{p}: unknown contact class 'rubbing' (known: arm-obstacle, self, inter-manipulator, workpiece-obstacle, workpiece-arm)"
            )
        );
        std::fs::write(&f, r#"{"model":"m.xml","expect":{"verdict":"no-path"}}"#).unwrap();
        assert_eq!(
            read_case(&f).unwrap_err().to_string(),
            format!("{p}: the verdict \"no-path\" needs expect.no_path (manipulator and reason)")
        );
        let missing = dir.join("missing");
        let e = discover(std::slice::from_ref(&missing));
        assert_eq!(
            e[0].case.as_ref().unwrap_err().to_string(),
            format!(
                "{}: no such case file or folder of case files",
                missing.display()
            )
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
