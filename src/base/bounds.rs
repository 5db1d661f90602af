//! The physical range of every number an input file may hold, checked once, at load, before anything
//! uses it (issue 36: `dt = nan` panicked, `dt = 0` hung, `mass = inf` gave successful grasps).
//!
//! Each kind of input file (scenario, object, layout, robot.toml, model config) has a table of
//! [`Rule`]s keyed by field path; [`check_document`] walks the parsed TOML document and holds every
//! number in it to the rule of its path. A number whose path has no rule is refused too, so a field
//! added without a bound cannot slip through (each table is tested against the shipped files and the
//! defaults). TOML spells `nan` and `inf` as literals: finiteness is part of every rule.
//!
//! Written here rather than taken from a validation crate (`validator`, `garde`): those check one
//! struct field at a time through derive attributes, but a bound here is a property of a *path* in a
//! file (`parts[].shapes[].points[][]`), shared by the optional and defaulted fields of nested tables,
//! and the error must name the file and the path as the user wrote it.

use std::path::Path;

use super::error::{Error, Result};

/// The range a number must lie in (always finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// `lo ≤ v ≤ hi`.
    Closed(f64, f64),
    /// `lo < v ≤ hi`.
    AboveTo(f64, f64),
    /// An integer with `lo ≤ v ≤ hi` (a count, an index, a seed).
    Int(i64, i64),
}

impl Bound {
    fn admits(&self, v: f64, integer: bool) -> bool {
        v.is_finite()
            && match *self {
                Bound::Closed(lo, hi) => lo <= v && v <= hi,
                Bound::AboveTo(lo, hi) => lo < v && v <= hi,
                Bound::Int(lo, hi) => integer && lo as f64 <= v && v <= hi as f64,
            }
    }

    /// "a finite number in (0, 0.01]" and the like.
    pub fn describe(&self) -> String {
        match *self {
            Bound::Closed(lo, hi) => format!("a finite number in [{lo}, {hi}]"),
            Bound::AboveTo(lo, hi) => format!("a finite number in ({lo}, {hi}]"),
            Bound::Int(lo, hi) => format!("an integer from {lo} to {hi}"),
        }
    }
}

/// The bound of the numbers at one field path, and what they are (with the unit).
///
/// The path is dotted keys; `[]` after a key stands for every element of an array (`points[][]`: every
/// coordinate of every point); `*` in a key stands for any text (`open.*`: a table keyed by joint names;
/// `w_*`: every key starting `w_`).
#[derive(Debug, Clone, Copy)]
pub struct Rule {
    pub path: &'static str,
    pub bound: Bound,
    pub what: &'static str,
}

/// Shorthand for a rule table.
pub const fn rule(path: &'static str, bound: Bound, what: &'static str) -> Rule {
    Rule { path, bound, what }
}

/// Rule tables by where they apply: `("", t)` to the whole document, `("settings", t)` to what is under
/// the top-level key `settings` (the paths in `t` start below it).
pub type Sections<'a> = [(&'a str, &'a [Rule])];

/// Every number of `doc` (from `path`) against `rules`; the first one out of its bound (or without a
/// rule) is an error naming the file, the field path as written (`parts[1].mass`) and the range.
pub fn check_document(path: &Path, doc: &toml::Value, rules: &[Rule]) -> Result<()> {
    check_sections(path, doc, &[("", rules)])
}

/// [`check_document`] with rule tables for parts of the document ([`Sections`]).
pub fn check_sections(path: &Path, doc: &toml::Value, sections: &Sections) -> Result<()> {
    let mut shown = Vec::new();
    let mut pattern = Vec::new();
    walk(path, doc, sections, &mut shown, &mut pattern)
}

fn walk(
    file: &Path,
    v: &toml::Value,
    sections: &Sections,
    shown: &mut Vec<String>,
    pattern: &mut Vec<String>,
) -> Result<()> {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                shown.push(k.clone());
                pattern.push(k.clone());
                let r = walk(file, x, sections, shown, pattern);
                shown.pop();
                pattern.pop();
                r?;
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            // The element's path is its array's with `[i]` (shown) or `[]` (matched) appended.
            let last_shown = shown.pop().unwrap_or_default();
            let last_pattern = pattern.pop().unwrap_or_default();
            let mut result = Ok(());
            for (i, x) in a.iter().enumerate() {
                shown.push(format!("{last_shown}[{i}]"));
                pattern.push(format!("{last_pattern}[]"));
                result = walk(file, x, sections, shown, pattern);
                shown.pop();
                pattern.pop();
                if result.is_err() {
                    break;
                }
            }
            shown.push(last_shown);
            pattern.push(last_pattern);
            result
        }
        toml::Value::Integer(i) => check_number(file, *i as f64, true, sections, shown, pattern),
        toml::Value::Float(f) => check_number(file, *f, false, sections, shown, pattern),
        _ => Ok(()),
    }
}

fn check_number(
    file: &Path,
    v: f64,
    integer: bool,
    sections: &Sections,
    shown: &[String],
    pattern: &[String],
) -> Result<()> {
    let field = shown.join(".");
    let rule = sections.iter().find_map(|(under, rules)| {
        let rest = if under.is_empty() {
            pattern
        } else if pattern.first().is_some_and(|k| k == under) {
            &pattern[1..]
        } else {
            return None;
        };
        rules.iter().find(|r| matches(r.path, rest))
    });
    let Some(rule) = rule else {
        return Err(Error::invalid(
            file,
            field,
            "no number here (no field of this file takes one at this path)",
        ));
    };
    if rule.bound.admits(v, integer) {
        return Ok(());
    }
    Err(Error::invalid(
        file,
        field,
        format!("{}: {}, not {v}", rule.what, rule.bound.describe()),
    ))
}

/// Whether the rule path `rule` (dotted, `*` for any text of a key) names the field whose segments are
/// `pattern`.
fn matches(rule: &str, pattern: &[String]) -> bool {
    let parts: Vec<&str> = rule.split('.').collect();
    parts.len() == pattern.len()
        && parts
            .iter()
            .zip(pattern)
            .all(|(r, p)| match r.split_once('*') {
                // `*` is any text of one key (`w_*`: keys starting `w_`; `*[]`: any key's elements).
                Some((pre, post)) => {
                    p.len() >= pre.len() + post.len()
                        && p.starts_with(pre)
                        && p.ends_with(post)
                        && !p[pre.len()..p.len() - post.len()].contains('[')
                }
                None => r == p,
            })
}

/// Largest input text file read (TOML, URDF): far above any real one (the largest shipped is ~60 KB),
/// so a file that large is a mistake, not an input.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: &[Rule] = &[
        rule("dt", Bound::AboveTo(0.0, 0.01), "a time step (s)"),
        rule(
            "parts[].mass",
            Bound::AboveTo(0.0, 100.0),
            "a part's mass (kg)",
        ),
        rule(
            "parts[].points[][]",
            Bound::Closed(-1.0, 1.0),
            "a coordinate (m)",
        ),
        rule("q.*", Bound::Closed(-7.0, 7.0), "a joint angle (rad)"),
        rule("w_*", Bound::Closed(0.0, 1.0), "a weight"),
        rule("n", Bound::Int(1, 10), "a count"),
    ];

    fn check(text: &str) -> std::result::Result<(), String> {
        let doc: toml::Value = toml::from_str(text).unwrap();
        check_document(Path::new("f.toml"), &doc, RULES).map_err(|e| e.to_string())
    }

    #[test]
    fn every_number_is_held_to_the_rule_of_its_path() {
        assert!(check("dt = 0.002\nn = 3\nq = { j1 = 0.5 }\n[[parts]]\nmass = 1.0\npoints = [[0.0, 0.1, 0.2]]").is_ok());
        let e = check("dt = nan").unwrap_err();
        assert!(
            e.contains("f.toml") && e.contains("`dt`") && e.contains("(0, 0.01]"),
            "{e}"
        );
        assert!(check("dt = 0.0").unwrap_err().contains("not 0"));
        let e = check("[[parts]]\nmass = 1.0\n[[parts]]\nmass = inf").unwrap_err();
        assert!(e.contains("`parts[1].mass`"), "{e}");
        let e = check("[[parts]]\nmass = 1.0\npoints = [[0.0, 0.0, 0.0], [0.0, 5.0, 0.0]]")
            .unwrap_err();
        assert!(e.contains("`parts[0].points[1][1]`"), "{e}");
        assert!(check("q = { j7 = -9.0 }").unwrap_err().contains("`q.j7`"));
        assert!(check("w_a = 0.5\nw_b = 1.0").is_ok());
        assert!(check("w_a = 2.0").unwrap_err().contains("`w_a`"));
        assert!(check("n = 2.5").unwrap_err().contains("an integer"));
        assert!(check("n = 11").is_err());
    }

    #[test]
    fn a_number_at_a_path_without_a_rule_is_refused() {
        let e = check("[[parts]]\nmass = 1.0\nvolume = 2.0").unwrap_err();
        assert!(
            e.contains("`parts[0].volume`") && e.contains("no number here"),
            "{e}"
        );
    }

    #[test]
    fn a_section_applies_its_rules_below_its_key() {
        let doc: toml::Value = toml::from_str("seed = 3\n[settings]\ndt = 0.5").unwrap();
        let top = [rule("seed", Bound::Int(0, 9), "a seed")];
        let e = check_sections(
            Path::new("s.toml"),
            &doc,
            &[("", &top), ("settings", RULES)],
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`settings.dt`") && e.contains("(0, 0.01]"),
            "{e}"
        );
    }
}
