//! The `bfa_constraint_*` parser: `<custom>` text entries of space-separated `key=value`
//! tokens (see `models/README.md`) -> [`Constraint`]s. A pure function over the entries'
//! text: no MuJoCo here (the loader reads the entries out of the compiled model).
//!
//! Two forms:
//! - arm: `manipulator=<name> arm=<k> [when=<region>] [end_in=<region>]
//!   [axis=x,y,z | direction=x,y,z] [tolerance_deg=<deg, default 5>]`;
//! - work-piece: `workpiece [when=<region>] orientation=fixed|level` or
//!   `workpiece [when=<region>] angle_deg=lo,hi` (planar).
//!
//! A region is `xmin,ymin,xmax,ymax` (planar; z unbounded) or
//! `xmin,ymin,zmin,xmax,ymax,zmax` (spatial).

use nalgebra::Vector3;

use crate::scene::{Bounds, Constraint, Dim, DirectionRule, Manipulator, OrientationRule};

/// One `<custom>` text entry: its name and its text (up to the first NUL).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TextEntry {
    /// The entry's name, the constraint's label.
    pub(super) label: String,
    /// The entry's text.
    pub(super) text: String,
}

/// A constraint entry that does not parse. Every variant names the entry (`label`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConstraintError {
    /// A token without `=`.
    #[error("custom text '{label}': token '{token}' is not key=value")]
    NotKeyValue { label: String, token: String },
    /// A key this form of constraint does not take.
    #[error("custom text '{label}': unknown key '{key}' (allowed here: {})", .allowed.join(", "))]
    UnknownKey {
        label: String,
        key: String,
        allowed: &'static [&'static str],
    },
    /// One of the comma-separated numbers of a value is not a finite number.
    #[error("custom text '{label}': {key}={value}: '{item}' is not a finite number")]
    NotFinite {
        label: String,
        key: String,
        value: String,
        item: String,
    },
    /// A region without 4 (planar) or 6 (spatial) numbers.
    #[error(
        "custom text '{label}': {key}={value}: a region is xmin,ymin,xmax,ymax (planar) or xmin,ymin,zmin,xmax,ymax,zmax (spatial)"
    )]
    RegionSize {
        label: String,
        key: String,
        value: String,
    },
    /// A region with a maximum below its minimum.
    #[error("custom text '{label}': {key}={value}: maximum below minimum")]
    RegionInverted {
        label: String,
        key: String,
        value: String,
    },
    /// `angle_deg` is not `lo,hi` with `lo <= hi`.
    #[error("custom text '{label}': angle_deg={value}: give lo,hi with lo <= hi")]
    AngleRange { label: String, value: String },
    /// A work-piece constraint without exactly one rule it can take.
    #[error(
        "custom text '{label}': a work-piece constraint needs orientation=fixed, orientation=level, or (planar) angle_deg=lo,hi"
    )]
    WorkpieceRule { label: String },
    /// An arm constraint without `manipulator=`.
    #[error("custom text '{label}': needs manipulator=<name> (or start with 'workpiece')")]
    NoManipulator { label: String },
    /// `manipulator=` names none of the model's manipulators (`known`).
    #[error(
        "custom text '{label}': names manipulator '{name}', which the model does not have (it has {})",
        quoted(.known)
    )]
    UnknownManipulator {
        label: String,
        name: String,
        known: Vec<String>,
    },
    /// `arm=` is missing or not one of the manipulator's arms.
    #[error(
        "custom text '{label}': needs arm=<1..{arms}> (manipulator '{manipulator}' has {arms} arms)"
    )]
    BadArm {
        label: String,
        manipulator: String,
        arms: usize,
    },
    /// A vector without 2 or 3 numbers.
    #[error("custom text '{label}': {key}={value}: give x,y,z")]
    VectorSize {
        label: String,
        key: String,
        value: String,
    },
    /// A zero vector.
    #[error("custom text '{label}': {key}={value}: zero vector")]
    ZeroVector {
        label: String,
        key: String,
        value: String,
    },
    /// Both `axis=` and `direction=`.
    #[error("custom text '{label}': give axis= or direction=, not both")]
    AxisAndDirection { label: String },
    /// `tolerance_deg` is not a number of degrees in 0..180.
    #[error("custom text '{label}': tolerance_deg={value}: give degrees in 0..180")]
    Tolerance { label: String, value: String },
    /// An arm constraint with neither a region nor a direction.
    #[error("custom text '{label}': constrains nothing: give end_in=, axis= or direction=")]
    ConstrainsNothing { label: String },
}

/// `'a', 'b'`: the names quoted, comma-separated.
fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The keys of a work-piece constraint.
const WORKPIECE_KEYS: &[&str] = &["when", "orientation", "angle_deg"];
/// The keys of an arm constraint.
const ARM_KEYS: &[&str] = &[
    "manipulator",
    "arm",
    "when",
    "end_in",
    "axis",
    "direction",
    "tolerance_deg",
];

/// The constraints of `entries` (the `bfa_constraint*` text entries, in order) for a model
/// of dimension `dim` with `manipulators`. The first entry that does not parse is the error.
pub(super) fn parse(
    entries: &[TextEntry],
    dim: Dim,
    manipulators: &[Manipulator],
) -> Result<Vec<Constraint>, ConstraintError> {
    let planar = matches!(dim, Dim::Planar { .. });
    entries
        .iter()
        .map(|e| parse_entry(e, planar, manipulators))
        .collect()
}

/// One entry, tokenised: its `key=value` pairs in the order written.
struct Entry<'a> {
    label: &'a str,
    planar: bool,
    kv: Vec<(String, String)>,
}

fn parse_entry(
    entry: &TextEntry,
    planar: bool,
    manipulators: &[Manipulator],
) -> Result<Constraint, ConstraintError> {
    let label = entry.label.as_str();
    let mut tokens = entry.text.split_whitespace();
    let head = tokens.next().unwrap_or("");
    let workpiece = head == "workpiece";
    // An empty entry is the one token "", which is not key=value.
    let rest: Vec<&str> = if workpiece {
        tokens.collect()
    } else {
        std::iter::once(head).chain(tokens).collect()
    };
    let mut kv: Vec<(String, String)> = Vec::new();
    for tok in rest {
        let Some((k, v)) = tok.split_once('=') else {
            return Err(ConstraintError::NotKeyValue {
                label: label.to_string(),
                token: tok.to_string(),
            });
        };
        kv.push((k.to_string(), v.to_string()));
    }
    let allowed = if workpiece { WORKPIECE_KEYS } else { ARM_KEYS };
    if let Some((k, _)) = kv.iter().find(|(k, _)| !allowed.contains(&k.as_str())) {
        return Err(ConstraintError::UnknownKey {
            label: label.to_string(),
            key: k.clone(),
            allowed,
        });
    }
    let e = Entry { label, planar, kv };
    if workpiece {
        e.workpiece()
    } else {
        e.arm(manipulators)
    }
}

impl Entry<'_> {
    fn label(&self) -> String {
        self.label.to_string()
    }

    /// The value of key `k` (its first occurrence).
    fn get(&self, k: &str) -> Option<&str> {
        self.kv
            .iter()
            .find(|(kk, _)| kk == k)
            .map(|(_, v)| v.as_str())
    }

    /// The comma-separated finite numbers of value `v` of key `k`.
    fn nums(&self, k: &str, v: &str) -> Result<Vec<f64>, ConstraintError> {
        v.split(',')
            .map(|x| {
                x.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|f| f.is_finite())
                    .ok_or_else(|| ConstraintError::NotFinite {
                        label: self.label(),
                        key: k.to_string(),
                        value: v.to_string(),
                        item: x.to_string(),
                    })
            })
            .collect()
    }

    /// The region of key `k`, if given.
    fn region(&self, k: &str) -> Result<Option<Bounds>, ConstraintError> {
        let Some(v) = self.get(k) else {
            return Ok(None);
        };
        let n = self.nums(k, v)?;
        let b = match (self.planar, n.len()) {
            (true, 4) => Bounds {
                min: Vector3::new(n[0], n[1], f64::NEG_INFINITY),
                max: Vector3::new(n[2], n[3], f64::INFINITY),
            },
            (false, 6) => Bounds {
                min: Vector3::new(n[0], n[1], n[2]),
                max: Vector3::new(n[3], n[4], n[5]),
            },
            _ => {
                return Err(ConstraintError::RegionSize {
                    label: self.label(),
                    key: k.to_string(),
                    value: v.to_string(),
                });
            }
        };
        if (0..3).any(|i| b.max[i] < b.min[i]) {
            return Err(ConstraintError::RegionInverted {
                label: self.label(),
                key: k.to_string(),
                value: v.to_string(),
            });
        }
        Ok(Some(b))
    }

    /// The unit vector of key `k`, if given (`x,y` is `x,y,0`).
    fn dir(&self, k: &str) -> Result<Option<Vector3<f64>>, ConstraintError> {
        let Some(v) = self.get(k) else {
            return Ok(None);
        };
        let n = self.nums(k, v)?;
        let u = match n.len() {
            2 => Vector3::new(n[0], n[1], 0.0),
            3 => Vector3::new(n[0], n[1], n[2]),
            _ => {
                return Err(ConstraintError::VectorSize {
                    label: self.label(),
                    key: k.to_string(),
                    value: v.to_string(),
                });
            }
        };
        if u.norm() < 1e-12 {
            return Err(ConstraintError::ZeroVector {
                label: self.label(),
                key: k.to_string(),
                value: v.to_string(),
            });
        }
        Ok(Some(u.normalize()))
    }

    /// A work-piece constraint: one rule, and `when`.
    fn workpiece(&self) -> Result<Constraint, ConstraintError> {
        let rule = match (self.get("orientation"), self.get("angle_deg")) {
            (Some("fixed"), None) => OrientationRule::Fixed,
            (Some("level"), None) => OrientationRule::Level,
            (None, Some(v)) if self.planar => {
                let n = self.nums("angle_deg", v)?;
                if n.len() != 2 || n[1] < n[0] {
                    return Err(ConstraintError::AngleRange {
                        label: self.label(),
                        value: v.to_string(),
                    });
                }
                OrientationRule::Angle {
                    lo: n[0].to_radians(),
                    hi: n[1].to_radians(),
                }
            }
            _ => {
                return Err(ConstraintError::WorkpieceRule {
                    label: self.label(),
                });
            }
        };
        Ok(Constraint::Workpiece {
            label: self.label(),
            when: self.region("when")?,
            rule,
        })
    }

    /// An arm constraint: the manipulator and arm, then the direction rule, the tolerance,
    /// `end_in` and `when`, checked in that order.
    fn arm(&self, manipulators: &[Manipulator]) -> Result<Constraint, ConstraintError> {
        let Some(mname) = self.get("manipulator") else {
            return Err(ConstraintError::NoManipulator {
                label: self.label(),
            });
        };
        let Some(mi) = manipulators.iter().position(|mm| mm.name == mname) else {
            return Err(ConstraintError::UnknownManipulator {
                label: self.label(),
                name: mname.to_string(),
                known: manipulators.iter().map(|mm| mm.name.clone()).collect(),
            });
        };
        let n_arms = manipulators[mi].arms.len();
        let arm = match self.get("arm").map(|v| v.parse::<usize>()) {
            Some(Ok(a)) if (1..=n_arms).contains(&a) => a,
            _ => {
                return Err(ConstraintError::BadArm {
                    label: self.label(),
                    manipulator: mname.to_string(),
                    arms: n_arms,
                });
            }
        };
        let direction = match (self.dir("axis")?, self.dir("direction")?) {
            (Some(_), Some(_)) => {
                return Err(ConstraintError::AxisAndDirection {
                    label: self.label(),
                });
            }
            (Some(u), None) => Some(DirectionRule::Axis(u)),
            (None, Some(u)) => Some(DirectionRule::Direction(u)),
            (None, None) => None,
        };
        let tolerance = match self.get("tolerance_deg") {
            None => 5f64.to_radians(),
            Some(v) => match v.parse::<f64>() {
                Ok(t) if t.is_finite() && (0.0..=180.0).contains(&t) => t.to_radians(),
                _ => {
                    return Err(ConstraintError::Tolerance {
                        label: self.label(),
                        value: v.to_string(),
                    });
                }
            },
        };
        let end_in = self.region("end_in")?;
        if end_in.is_none() && direction.is_none() {
            return Err(ConstraintError::ConstrainsNothing {
                label: self.label(),
            });
        }
        Ok(Constraint::Arm {
            label: self.label(),
            manipulator: mi,
            arm,
            when: self.region("when")?,
            end_in,
            direction,
            tolerance,
        })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{UnitQuaternion, Vector3};

    use super::*;
    use crate::scene::{Arm, JointKind};

    /// A planar manipulator `name` with `n` arms (only the names and the arm count matter).
    fn manipulator(name: &str, n: usize) -> Manipulator {
        let arm = |k: usize| Arm {
            body: format!("{name}_b{k}"),
            joint: format!("{name}_j{k}"),
            geom: format!("{name}_arm{k}"),
            length: 0.5,
            radius: 0.02,
            qpos_adr: k - 1,
            qpos0: vec![0.0],
            local_vector: Vector3::new(0.5, 0.0, 0.0),
            body_quat: UnitQuaternion::identity(),
            axis: Vector3::z(),
            range: None,
        };
        Manipulator {
            name: name.to_string(),
            kind: JointKind::Hinge { sign: 1.0 },
            base: Vector3::zeros(),
            base_parent_quat: UnitQuaternion::identity(),
            arms: (1..=n).map(arm).collect(),
            tip_site: format!("{name}_tip"),
            start: Vec::new(),
            goal: Vec::new(),
            start_body_quats: Vec::new(),
        }
    }

    const PLANAR: Dim = Dim::Planar { z: 0.0 };

    fn entry(label: &str, text: &str) -> TextEntry {
        TextEntry {
            label: label.to_string(),
            text: text.to_string(),
        }
    }

    fn parse_one(dim: Dim, text: &str) -> Result<Constraint, ConstraintError> {
        let mans = [manipulator("m1", 3), manipulator("m2", 2)];
        parse(&[entry("bfa_constraint_c", text)], dim, &mans).map(|mut v| v.remove(0))
    }

    /// The message of the error `text` gives (the loader prefixes the file's path).
    fn message(dim: Dim, text: &str) -> String {
        parse_one(dim, text)
            .expect_err("the entry must be rejected")
            .to_string()
    }

    fn close(a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        (a - b).norm() < 1e-12
    }

    #[test]
    fn an_arm_constraint_takes_every_documented_key() {
        let c = parse_one(
            PLANAR,
            "manipulator=m2 arm=2 when=-1,-2,3,4 end_in=0,0,1,1 axis=1,1 tolerance_deg=10",
        )
        .unwrap();
        let Constraint::Arm {
            label,
            manipulator,
            arm,
            when,
            end_in,
            direction,
            tolerance,
        } = c
        else {
            panic!("an arm constraint: {c:?}");
        };
        assert_eq!(label, "bfa_constraint_c");
        assert_eq!((manipulator, arm), (1, 2));
        let when = when.unwrap();
        assert_eq!(when.min, Vector3::new(-1.0, -2.0, f64::NEG_INFINITY));
        assert_eq!(when.max, Vector3::new(3.0, 4.0, f64::INFINITY));
        let end_in = end_in.unwrap();
        assert_eq!(end_in.min, Vector3::new(0.0, 0.0, f64::NEG_INFINITY));
        assert_eq!(end_in.max, Vector3::new(1.0, 1.0, f64::INFINITY));
        let Some(DirectionRule::Axis(u)) = direction else {
            panic!("an axis: {direction:?}");
        };
        assert!(close(&u, &Vector3::new(1.0, 1.0, 0.0).normalize()));
        assert_eq!(tolerance, 10f64.to_radians());
    }

    #[test]
    fn a_direction_with_the_default_tolerance_and_a_spatial_region() {
        let c = parse_one(
            Dim::Spatial,
            "manipulator=m1 arm=3 direction=0,0,2 end_in=0,0,0,1,2,3",
        )
        .unwrap();
        let Constraint::Arm {
            when,
            end_in,
            direction,
            tolerance,
            ..
        } = c
        else {
            panic!("an arm constraint: {c:?}");
        };
        assert_eq!(when, None);
        let end_in = end_in.unwrap();
        assert_eq!(end_in.min, Vector3::zeros());
        assert_eq!(end_in.max, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(direction, Some(DirectionRule::Direction(Vector3::z())));
        assert_eq!(tolerance, 5f64.to_radians());
    }

    #[test]
    fn work_piece_constraints_take_each_rule() {
        let rule = |dim, text| match parse_one(dim, text).unwrap() {
            Constraint::Workpiece { rule, .. } => rule,
            c => panic!("a work-piece constraint: {c:?}"),
        };
        assert_eq!(
            rule(PLANAR, "workpiece orientation=fixed"),
            OrientationRule::Fixed
        );
        assert_eq!(
            rule(Dim::Spatial, "workpiece orientation=level"),
            OrientationRule::Level
        );
        assert_eq!(
            rule(PLANAR, "workpiece angle_deg=-30,45"),
            OrientationRule::Angle {
                lo: (-30f64).to_radians(),
                hi: 45f64.to_radians()
            }
        );
        let c = parse_one(PLANAR, "workpiece when=0,0,1,1 orientation=fixed").unwrap();
        assert_eq!(c.label(), "bfa_constraint_c");
        let Constraint::Workpiece { when, .. } = c else {
            panic!("a work-piece constraint");
        };
        assert_eq!(when.unwrap().max, Vector3::new(1.0, 1.0, f64::INFINITY));
    }

    #[test]
    fn entries_keep_their_order_and_no_entries_are_no_constraints() {
        let mans = [manipulator("m1", 3)];
        let got = parse(
            &[
                entry("bfa_constraint_b", "workpiece orientation=fixed"),
                entry("bfa_constraint_a", "manipulator=m1 arm=1 axis=1,0"),
            ],
            PLANAR,
            &mans,
        )
        .unwrap();
        let labels: Vec<&str> = got.iter().map(|c| c.label()).collect();
        assert_eq!(labels, ["bfa_constraint_b", "bfa_constraint_a"]);
        assert_eq!(parse(&[], PLANAR, &mans).unwrap(), Vec::new());
    }

    #[test]
    fn the_first_bad_entry_is_the_error() {
        let mans = [manipulator("m1", 3)];
        let e = parse(
            &[
                entry("bfa_constraint_ok", "workpiece orientation=fixed"),
                entry("bfa_constraint_bad1", "arm"),
                entry("bfa_constraint_bad2", "x"),
            ],
            PLANAR,
            &mans,
        )
        .unwrap_err();
        assert_eq!(
            e,
            ConstraintError::NotKeyValue {
                label: "bfa_constraint_bad1".into(),
                token: "arm".into()
            }
        );
    }

    #[test]
    fn unknown_keys_are_named_with_the_allowed_ones() {
        assert_eq!(
            message(PLANAR, "manipulator=m1 arm=1 axis=1,0 colour=red"),
            "custom text 'bfa_constraint_c': unknown key 'colour' (allowed here: manipulator, \
             arm, when, end_in, axis, direction, tolerance_deg)"
        );
        assert_eq!(
            message(PLANAR, "workpiece orientation=fixed arm=1"),
            "custom text 'bfa_constraint_c': unknown key 'arm' (allowed here: when, \
             orientation, angle_deg)"
        );
    }

    #[test]
    fn tokens_without_a_value_and_empty_entries_are_not_key_value() {
        assert_eq!(
            message(PLANAR, "manipulator=m1 arm"),
            "custom text 'bfa_constraint_c': token 'arm' is not key=value"
        );
        assert_eq!(
            message(PLANAR, "   "),
            "custom text 'bfa_constraint_c': token '' is not key=value"
        );
    }

    #[test]
    fn bad_numbers_are_named_with_their_key() {
        let cases = [
            (
                "manipulator=m1 arm=1 end_in=0,0,x,1",
                "end_in=0,0,x,1: 'x' is not a finite number",
            ),
            (
                "manipulator=m1 arm=1 end_in=0, inf,1,1",
                "token 'inf,1,1' is not key=value",
            ),
            (
                "manipulator=m1 arm=1 end_in=0,inf,1,1",
                "end_in=0,inf,1,1: 'inf' is not a finite number",
            ),
            (
                "manipulator=m1 arm=1 axis=1,NaN",
                "axis=1,NaN: 'NaN' is not a finite number",
            ),
            (
                "manipulator=m1 arm=1 end_in=0,0,1",
                "end_in=0,0,1: a region is xmin,ymin,xmax,ymax (planar) or \
                 xmin,ymin,zmin,xmax,ymax,zmax (spatial)",
            ),
            (
                "manipulator=m1 arm=1 end_in=0,2,1,1",
                "end_in=0,2,1,1: maximum below minimum",
            ),
            (
                "manipulator=m1 arm=1 axis=1,0,0,0",
                "axis=1,0,0,0: give x,y,z",
            ),
            (
                "manipulator=m1 arm=1 direction=0,0",
                "direction=0,0: zero vector",
            ),
            (
                "manipulator=m1 arm=1 axis=1,0 tolerance_deg=190",
                "tolerance_deg=190: give degrees in 0..180",
            ),
            (
                "manipulator=m1 arm=1 axis=1,0 tolerance_deg=ten",
                "tolerance_deg=ten: give degrees in 0..180",
            ),
            (
                "workpiece angle_deg=10,-10",
                "angle_deg=10,-10: give lo,hi with lo <= hi",
            ),
            (
                "workpiece angle_deg=10",
                "angle_deg=10: give lo,hi with lo <= hi",
            ),
            (
                "workpiece angle_deg=a,1",
                "angle_deg=a,1: 'a' is not a finite number",
            ),
        ];
        for (text, want) in cases {
            assert_eq!(
                message(PLANAR, text),
                format!("custom text 'bfa_constraint_c': {want}"),
                "{text}"
            );
        }
        // Spatial regions have six numbers.
        assert_eq!(
            message(Dim::Spatial, "workpiece orientation=level when=0,0,1,1"),
            "custom text 'bfa_constraint_c': when=0,0,1,1: a region is xmin,ymin,xmax,ymax \
             (planar) or xmin,ymin,zmin,xmax,ymax,zmax (spatial)"
        );
    }

    #[test]
    fn a_missing_or_unknown_manipulator_is_named() {
        assert_eq!(
            message(PLANAR, "arm=1 axis=1,0"),
            "custom text 'bfa_constraint_c': needs manipulator=<name> (or start with 'workpiece')"
        );
        assert_eq!(
            parse_one(PLANAR, "manipulator=m9 arm=1 axis=1,0").unwrap_err(),
            ConstraintError::UnknownManipulator {
                label: "bfa_constraint_c".into(),
                name: "m9".into(),
                known: vec!["m1".into(), "m2".into()],
            }
        );
        assert_eq!(
            message(PLANAR, "manipulator=m9 arm=1 axis=1,0"),
            "custom text 'bfa_constraint_c': names manipulator 'm9', which the model does not \
             have (it has 'm1', 'm2')"
        );
    }

    #[test]
    fn a_missing_or_out_of_range_arm_is_named() {
        for text in [
            "manipulator=m2 axis=1,0",
            "manipulator=m2 arm=0 axis=1,0",
            "manipulator=m2 arm=3 axis=1,0",
            "manipulator=m2 arm=-1 axis=1,0",
        ] {
            assert_eq!(
                message(PLANAR, text),
                "custom text 'bfa_constraint_c': needs arm=<1..2> (manipulator 'm2' has 2 arms)",
                "{text}"
            );
        }
    }

    #[test]
    fn rules_that_conflict_or_are_missing_are_rejected() {
        assert_eq!(
            message(PLANAR, "manipulator=m1 arm=1 axis=1,0 direction=0,1"),
            "custom text 'bfa_constraint_c': give axis= or direction=, not both"
        );
        assert_eq!(
            message(PLANAR, "manipulator=m1 arm=1 when=0,0,1,1"),
            "custom text 'bfa_constraint_c': constrains nothing: give end_in=, axis= or direction="
        );
        let rule = "custom text 'bfa_constraint_c': a work-piece constraint needs \
                    orientation=fixed, orientation=level, or (planar) angle_deg=lo,hi";
        for (dim, text) in [
            (PLANAR, "workpiece"),
            (PLANAR, "workpiece orientation=upright"),
            (PLANAR, "workpiece orientation=fixed angle_deg=0,1"),
            (Dim::Spatial, "workpiece angle_deg=0,1"),
        ] {
            assert_eq!(message(dim, text), rule, "{text}");
        }
    }

    #[test]
    fn checks_run_in_the_loaders_order() {
        // The manipulator before the arm, the arm before the direction, the direction before
        // the tolerance, end_in before "constrains nothing", and that before when.
        let label = || "bfa_constraint_c".to_string();
        assert!(matches!(
            parse_one(PLANAR, "arm=9 manipulator=m9"),
            Err(ConstraintError::UnknownManipulator { .. })
        ));
        assert!(matches!(
            parse_one(PLANAR, "manipulator=m1 arm=9 axis=0,0"),
            Err(ConstraintError::BadArm { .. })
        ));
        assert_eq!(
            parse_one(PLANAR, "manipulator=m1 arm=1 tolerance_deg=x direction=0,0"),
            Err(ConstraintError::ZeroVector {
                label: label(),
                key: "direction".into(),
                value: "0,0".into()
            })
        );
        assert!(matches!(
            parse_one(PLANAR, "manipulator=m1 arm=1 end_in=1 tolerance_deg=x"),
            Err(ConstraintError::Tolerance { .. })
        ));
        assert!(matches!(
            parse_one(PLANAR, "manipulator=m1 arm=1 when=1 end_in=1"),
            Err(ConstraintError::RegionSize { key, .. }) if key == "end_in"
        ));
        assert!(matches!(
            parse_one(PLANAR, "manipulator=m1 arm=1 when=1"),
            Err(ConstraintError::ConstrainsNothing { .. })
        ));
        assert!(matches!(
            parse_one(PLANAR, "manipulator=m1 arm=1 axis=1,0 when=1"),
            Err(ConstraintError::RegionSize { key, .. }) if key == "when"
        ));
    }
}
