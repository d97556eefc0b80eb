//! The planners' answer: a path, or the reason there is none. One type shared by
//! single-manipulator planning ([`crate::planner::Verdict`]) and cooperative planning
//! ([`crate::coop::CoopVerdict`]), which name it with their own step and reason types.

/// A planner's answer: `Path` with one `Step` per step of the walk, or `NoPath` with the
/// reason `Why` (at this resolution; BFA is complete on the discrete model, so `NoPath`
/// proves there is no walk there).
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict<Step, Why> {
    /// A path, one entry per step, start first and goal last.
    Path(Vec<Step>),
    /// No path at this resolution.
    NoPath(Why),
}

impl<Step, Why> Verdict<Step, Why> {
    /// Whether this is a path.
    pub fn is_path(&self) -> bool {
        matches!(self, Verdict::Path(_))
    }

    /// The path's steps, if there is a path.
    pub fn path(&self) -> Option<&[Step]> {
        match self {
            Verdict::Path(steps) => Some(steps),
            Verdict::NoPath(_) => None,
        }
    }

    /// The reason there is no path, if there is none.
    pub fn no_path(&self) -> Option<&Why> {
        match self {
            Verdict::Path(_) => None,
            Verdict::NoPath(why) => Some(why),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_helpers_agree_with_the_variant() {
        let path: Verdict<u8, &str> = Verdict::Path(vec![1, 2]);
        assert!(path.is_path());
        assert_eq!(path.path(), Some(&[1u8, 2][..]));
        assert_eq!(path.no_path(), None);
        let none: Verdict<u8, &str> = Verdict::NoPath("blocked");
        assert!(!none.is_path());
        assert_eq!(none.path(), None);
        assert_eq!(none.no_path(), Some(&"blocked"));
    }

    /// Plans and test messages print verdicts with `{:?}`: the generic type prints the same
    /// text as the two enums it replaced (variant names only, no type name).
    #[test]
    fn debug_text_names_only_the_variant() {
        let path: Verdict<u8, &str> = Verdict::Path(vec![1]);
        assert_eq!(format!("{path:?}"), "Path([1])");
        let none: Verdict<u8, &str> = Verdict::NoPath("x");
        assert_eq!(format!("{none:?}"), "NoPath(\"x\")");
    }
}
