//! Regression runs: a candidate run against a baseline, per object × robot and overall. The change in
//! success is tested with a two-sided Fisher exact test (small counts: 5–20 episodes per object), the
//! per-object p-values Holm-corrected; a significant drop, a drop beyond `max_drop`, or a success rate
//! under `min_success` is a regression. Output: a Markdown summary fit for a pull-request comment and
//! JUnit XML (one test case per object × robot) for CI systems.
//!
//! Success is counted over the episodes that reached a grasp verdict; faults (sim, segmenter) are the
//! run's, not the grasp's. A run with faults in more than `max_fault_rate` of its episodes cannot be
//! compared at all: a dead segmenter server would otherwise read as a collapse of grasping. Such a
//! comparison is reported *not valid*, with no regression judged.
//!
//! Fisher's test and Holm's step-down are a few lines each; the statistics crates we know (`statrs`)
//! offer distributions but neither test.

use std::fmt::Write;

use serde::Serialize;

use super::conditions::{dimensions, Dimension, DimensionChange};
use super::{ObjectSummary, Report};

/// When a change counts as a regression.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Thresholds {
    /// Significance level of the Holm-corrected Fisher test.
    pub alpha: f64,
    /// A drop in success rate larger than this is a regression regardless of significance.
    pub max_drop: Option<f64>,
    /// A candidate success rate below this is a regression.
    pub min_success: Option<f64>,
    /// Faults (sim + segmenter) in more than this fraction of either run's episodes make the
    /// comparison not valid (`None`: the scenario's, else [`super::DEFAULT_MAX_FAULT_RATE`]).
    pub max_fault_rate: Option<f64>,
}

impl Thresholds {
    /// Command-line values where given, else the candidate scenario's `[thresholds]`.
    pub fn or_scenario(self, scenario: &super::ScenarioThresholds) -> Self {
        Thresholds {
            alpha: self.alpha,
            max_drop: self.max_drop.or(scenario.max_drop),
            min_success: self.min_success.or(scenario.min_success),
            max_fault_rate: self.max_fault_rate.or(scenario.max_fault_rate),
        }
    }
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            alpha: 0.05,
            max_drop: None,
            min_success: None,
            max_fault_rate: None,
        }
    }
}

/// One object × robot (or the overall line).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    pub object: String,
    pub robot: String,
    pub baseline: (usize, usize),
    pub candidate: (usize, usize),
    /// Candidate minus baseline success rate.
    pub delta: f64,
    /// Two-sided Fisher exact p-value.
    pub p: f64,
    /// Holm-corrected across the objects (the overall line keeps its own p).
    pub p_adjusted: f64,
    /// Why this is a regression, if it is.
    pub regression: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    pub thresholds: Thresholds,
    pub objects: Vec<Change>,
    pub overall: Change,
    /// Objects present in only one of the two runs.
    pub unmatched: Vec<String>,
    /// Why the comparison is not valid (faults over the threshold); empty when it is.
    pub invalid: Vec<String>,
    /// The engines of a cross-engine comparison (baseline, candidate): each run on one engine, not the
    /// same one, so rows are matched by object × robot (a rapier run against a MuJoCo run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub engines: Option<(String, String)>,
    /// The dimension the user said the change is in (`--across`), if they said.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub across: Option<Dimension>,
    /// Each dimension of the two runs, held equal or changed (empty when a report predates them).
    pub dimensions: Vec<DimensionChange>,
}

impl Comparison {
    /// "Changed: engine rapier → mujoco. Held equal: sensor analytic, …" (None when unknown).
    pub fn conditions_line(&self) -> Option<String> {
        if self.dimensions.is_empty() {
            return None;
        }
        let list = |changed: bool| {
            let v: Vec<String> = self
                .dimensions
                .iter()
                .filter(|d| d.changed() == changed)
                .map(DimensionChange::describe)
                .collect();
            if v.is_empty() {
                "nothing".to_string()
            } else {
                v.join(", ")
            }
        };
        let declared = self.across.map_or(String::new(), |a| {
            format!(" (declared: across {})", a.name())
        });
        Some(format!(
            "Changed{declared}: {}. Held equal: {}.",
            list(true),
            list(false)
        ))
    }

    pub fn is_valid(&self) -> bool {
        self.invalid.is_empty()
    }

    /// Regressions judged (none when the comparison is not valid).
    pub fn regressions(&self) -> usize {
        self.objects
            .iter()
            .filter(|c| c.regression.is_some())
            .count()
            + usize::from(self.overall.regression.is_some())
    }
}

fn ln_factorial(n: usize) -> f64 {
    (2..=n).map(|k| (k as f64).ln()).sum()
}

/// Two-sided Fisher exact test of the 2×2 table [[a, b], [c, d]]: the probability, under fixed margins,
/// of every table at most as likely as the observed one.
pub fn fisher_exact(a: usize, b: usize, c: usize, d: usize) -> f64 {
    let (row1, row2, col1) = (a + b, c + d, a + c);
    let n = row1 + row2;
    let ln_p = |x: usize| {
        // P(top-left = x) = C(row1, x) C(row2, col1 − x) / C(n, col1)
        ln_factorial(row1) - ln_factorial(x) - ln_factorial(row1 - x) + ln_factorial(row2)
            - ln_factorial(col1 - x)
            - ln_factorial(row2 + x - col1)
            - (ln_factorial(n) - ln_factorial(col1) - ln_factorial(n - col1))
    };
    let lo = col1.saturating_sub(row2);
    let hi = col1.min(row1);
    let observed = ln_p(a);
    let p: f64 = (lo..=hi)
        .map(ln_p)
        .filter(|&l| l <= observed + 1e-7)
        .map(f64::exp)
        .sum();
    p.min(1.0)
}

/// Holm's step-down adjustment of `p` (same order out as in).
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut adjusted = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

fn change(object: &str, robot: &str, base: (usize, usize), cand: (usize, usize)) -> Change {
    let rate = |(k, n): (usize, usize)| k as f64 / n.max(1) as f64;
    let p = fisher_exact(base.0, base.1 - base.0, cand.0, cand.1 - cand.0);
    Change {
        object: object.to_string(),
        robot: robot.to_string(),
        baseline: base,
        candidate: cand,
        delta: rate(cand) - rate(base),
        p,
        p_adjusted: p,
        regression: None,
    }
}

fn judge(c: &mut Change, t: &Thresholds) {
    let rate = c.candidate.0 as f64 / c.candidate.1.max(1) as f64;
    c.regression = if c.delta < 0.0 && c.p_adjusted < t.alpha {
        Some(format!(
            "significant drop (p = {:.4} after Holm, α = {})",
            c.p_adjusted, t.alpha
        ))
    } else if t.max_drop.is_some_and(|m| -c.delta > m + 1e-12) {
        Some(format!(
            "dropped {:.1} points, more than max_drop {:.1}",
            -100.0 * c.delta,
            100.0 * t.max_drop.unwrap_or(0.0)
        ))
    } else if t.min_success.is_some_and(|m| rate < m - 1e-12) {
        Some(format!(
            "success {:.1} % below min_success {:.1} %",
            100.0 * rate,
            100.0 * t.min_success.unwrap_or(0.0)
        ))
    } else {
        None
    };
}

/// Why `report` (the `which` run) cannot be compared: its faults are over `max` of its episodes.
fn fault_excess(which: &str, report: &Report, max: f64) -> Option<String> {
    let faults = report.sim_faults + report.segmenter_faults;
    (report.fault_rate() > max + 1e-12).then(|| {
        format!(
            "the {which} has faults in {faults} of {} episodes ({:.1} %: {} sim, {} segmenter), over max_fault_rate {:.1} %",
            report.episodes,
            100.0 * report.fault_rate(),
            report.sim_faults,
            report.segmenter_faults,
            100.0 * max
        )
    })
}

/// The engines of two single-engine runs on different engines, else `None` (rows then match by engine
/// too, so a run of both engines compares each engine's rows with its own).
fn cross_engine(
    baseline: &Report,
    candidate: &Report,
) -> Option<(
    crate::stage::physics::EngineKind,
    crate::stage::physics::EngineKind,
)> {
    let only = |r: &Report| {
        let first = r.objects.first()?.engine;
        r.objects.iter().all(|o| o.engine == first).then_some(first)
    };
    match (only(baseline), only(candidate)) {
        (Some(b), Some(c)) if b != c => Some((b, c)),
        _ => None,
    }
}

/// Compares two reports.
pub fn compare(baseline: &Report, candidate: &Report, thresholds: Thresholds) -> Comparison {
    compare_across(baseline, candidate, thresholds, None)
}

/// Why a comparison said to be across `across` is not one: another dimension changed too (or the
/// declared one did not), which would confound the change with another.
fn confounded(across: Dimension, dims: &[DimensionChange]) -> Vec<String> {
    let mut out: Vec<String> = dims
        .iter()
        .filter(|d| d.changed() && d.dimension != across)
        .map(|d| {
            format!(
                "a comparison across {} changed {} too",
                across.name(),
                d.describe()
            )
        })
        .collect();
    if dims.iter().any(|d| d.dimension == across && !d.changed()) {
        out.push(format!(
            "a comparison across {} holds it equal",
            across.name()
        ));
    }
    out
}

/// Compares two reports whose runs the user says differ in `across` (`--across`): the comparison is
/// not valid when another dimension differs too.
pub fn compare_across(
    baseline: &Report,
    candidate: &Report,
    thresholds: Thresholds,
    across: Option<Dimension>,
) -> Comparison {
    let max_faults = thresholds
        .max_fault_rate
        .unwrap_or(super::DEFAULT_MAX_FAULT_RATE);
    let mut invalid: Vec<String> = [("baseline", baseline), ("candidate", candidate)]
        .into_iter()
        .filter_map(|(which, r)| fault_excess(which, r, max_faults))
        .collect();
    let dims = dimensions(&baseline.conditions, &candidate.conditions);
    if let Some(a) = across {
        invalid.extend(confounded(a, &dims));
    }
    let engines = cross_engine(baseline, candidate);
    let key = |o: &ObjectSummary| {
        let engine = engines.is_none().then_some(o.engine);
        (o.object.clone(), o.part.clone(), o.robot.clone(), engine)
    };
    // The part joins the object's name only where a run asks for one object by two parts.
    let parts_of = |name: &str| {
        baseline
            .objects
            .iter()
            .filter(|o| o.object == name)
            .map(|o| &o.part)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    };
    let name = |o: &ObjectSummary| {
        if parts_of(&o.object) > 1 {
            format!("{} {}", o.object, o.part)
        } else {
            o.object.clone()
        }
    };
    let label = |o: &ObjectSummary| {
        if engines.is_some() {
            o.robot.clone()
        } else {
            o.robot_label()
        }
    };
    let mut objects = Vec::new();
    let mut unmatched = Vec::new();
    for b in &baseline.objects {
        match candidate.objects.iter().find(|c| key(c) == key(b)) {
            Some(c) => objects.push(change(
                &name(b),
                &label(b),
                (b.successes, b.verdicts()),
                (c.successes, c.verdicts()),
            )),
            None => unmatched.push(format!("{} × {} (baseline only)", name(b), b.robot_label())),
        }
    }
    for c in &candidate.objects {
        if !baseline.objects.iter().any(|b| key(b) == key(c)) {
            unmatched.push(format!(
                "{} × {} (candidate only)",
                name(c),
                c.robot_label()
            ));
        }
    }
    let adjusted = holm(&objects.iter().map(|c| c.p).collect::<Vec<_>>());
    let valid = invalid.is_empty();
    for (c, p) in objects.iter_mut().zip(adjusted) {
        c.p_adjusted = p;
        if valid {
            judge(c, &thresholds);
        }
    }
    let mut overall = change(
        "overall",
        "all",
        (baseline.successes, baseline.verdicts()),
        (candidate.successes, candidate.verdicts()),
    );
    if valid {
        judge(&mut overall, &thresholds);
    }
    Comparison {
        thresholds: Thresholds {
            max_fault_rate: Some(max_faults),
            ..thresholds
        },
        objects,
        overall,
        unmatched,
        invalid,
        engines: engines.map(|(b, c)| (b.to_string(), c.to_string())),
        across,
        dimensions: dims,
    }
}

impl Comparison {
    /// A Markdown summary for a pull-request comment.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let verdict = match (self.is_valid(), self.regressions()) {
            (false, _) => "**not valid** (no regression judged)".to_string(),
            (true, 0) => "no regression".to_string(),
            (true, n) => format!("**{n} regression(s)**"),
        };
        let _ = writeln!(s, "### partgrasp compare: {verdict}\n");
        for why in &self.invalid {
            let _ = writeln!(s, "> Not valid: {why}.\n");
        }
        if let Some((b, c)) = &self.engines {
            let _ = writeln!(
                s,
                "Across engines: baseline on {b}, candidate on {c}; rows are matched by object × robot.\n"
            );
        }
        if let Some(line) = self.conditions_line() {
            let _ = writeln!(s, "{line}\n");
        }
        let judged = if self.is_valid() { "ok" } else { "not judged" };
        let _ = writeln!(
            s,
            "| object | robot | baseline | candidate | change | p (Fisher) | p (Holm) | verdict |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        for c in self.objects.iter().chain(std::iter::once(&self.overall)) {
            let _ = writeln!(
                s,
                "| {} | {} | {}/{} | {}/{} | {:+.1} pts | {:.4} | {:.4} | {} |",
                c.object,
                c.robot,
                c.baseline.0,
                c.baseline.1,
                c.candidate.0,
                c.candidate.1,
                100.0 * c.delta,
                c.p,
                c.p_adjusted,
                c.regression.as_deref().unwrap_or(judged)
            );
        }
        if !self.unmatched.is_empty() {
            let _ = writeln!(s, "\nNot compared: {}", self.unmatched.join(", "));
        }
        s
    }

    /// JUnit XML: one test case per object × robot plus the overall line; a regression is a failure.
    pub fn junit(&self, suite: &str) -> String {
        let esc = super::escape_xml;
        let cases: Vec<&Change> = self.objects.iter().chain([&self.overall]).collect();
        let failures = cases.iter().filter(|c| c.regression.is_some()).count();
        // The run's validity is a test case of its own: an error (not a failure) when faults are over
        // the threshold, and the grasp cases are then skipped, not passed.
        let errors = usize::from(!self.is_valid());
        let skipped = if self.is_valid() { 0 } else { cases.len() };
        let tests = cases.len() + 1;
        let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        let _ = writeln!(
            s,
            "<testsuites name=\"partgrasp compare\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\">"
        );
        let _ = writeln!(
            s,
            "  <testsuite name=\"{}\" tests=\"{tests}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\">",
            esc(suite)
        );
        let validity = match self.invalid.as_slice() {
            [] => "<system-out>faults within max_fault_rate</system-out>".to_string(),
            why => format!(
                "<error message=\"{}\" type=\"invalid\"/>",
                esc(&why.join("; "))
            ),
        };
        let _ = writeln!(
            s,
            "    <testcase classname=\"{}\" name=\"run validity\" time=\"0\">{validity}</testcase>",
            esc(suite)
        );
        for c in cases {
            let name = esc(&format!("{} × {}", c.object, c.robot));
            let detail = format!(
                "baseline {}/{}, candidate {}/{}, change {:+.1} points, p {:.4}, Holm p {:.4}",
                c.baseline.0,
                c.baseline.1,
                c.candidate.0,
                c.candidate.1,
                100.0 * c.delta,
                c.p,
                c.p_adjusted
            );
            match &c.regression {
                None if !self.is_valid() => {
                    let _ = writeln!(
                        s,
                        "    <testcase classname=\"{}\" name=\"{name}\" time=\"0\"><skipped message=\"not valid\"/><system-out>{}</system-out></testcase>",
                        esc(suite),
                        esc(&detail)
                    );
                }
                None => {
                    let _ = writeln!(
                        s,
                        "    <testcase classname=\"{}\" name=\"{name}\" time=\"0\"><system-out>{}</system-out></testcase>",
                        esc(suite),
                        esc(&detail)
                    );
                }
                Some(why) => {
                    let _ = writeln!(
                        s,
                        "    <testcase classname=\"{}\" name=\"{name}\" time=\"0\"><failure message=\"{}\" type=\"regression\">{}</failure></testcase>",
                        esc(suite),
                        esc(why),
                        esc(&detail)
                    );
                }
            }
        }
        s.push_str("  </testsuite>\n</testsuites>\n");
        s
    }
}
