//! The range of every number a scenario file may hold (`base::bounds`): its own fields and
//! `[thresholds]` here, `[settings.*]` in `episode::bounds`. `placements` is bounded (and the episode
//! count, [`MAX_EPISODES`]) because `placements = 1e12` exhausted memory before a single episode ran.

use crate::base::bounds::{rule, Bound, Rule, Sections};

use Bound::{Closed, Int};

/// `scenario.toml`'s own fields and `[thresholds]`.
pub const SCENARIO_RULES: &[Rule] = &[
    rule("seed", Int(0, i64::MAX), "the scenario's seed"),
    rule(
        "placements",
        Int(1, 100_000),
        "seeded placements per object",
    ),
    rule("thresholds.min_success", Closed(0.0, 1.0), "a success rate"),
    rule(
        "thresholds.max_drop",
        Closed(0.0, 1.0),
        "a drop in success rate",
    ),
    rule(
        "thresholds.max_fault_rate",
        Closed(0.0, 1.0),
        "a fraction of episodes",
    ),
];

/// Every number of a scenario file: its own, and its `[settings]`.
pub const SCENARIO_SECTIONS: &Sections = &[
    ("", SCENARIO_RULES),
    ("settings", crate::episode::bounds::SETTINGS_RULES),
];

/// Most episodes one scenario may expand to (objects × robots × prompt forms × placements): far above
/// grasp20's 400, and below what the episode list alone would need gigabytes for.
pub const MAX_EPISODES: usize = 1_000_000;

#[cfg(test)]
mod tests {
    use super::*;

    /// Every numeric field of the settings has a rule, and every default lies inside it: a field added
    /// without a bound fails here (its default would be "no number here").
    #[test]
    fn every_settings_field_has_a_rule_and_the_defaults_are_inside_it() {
        let settings = toml::Value::try_from(crate::episode::EpisodeSettings::default()).unwrap();
        let thresholds = toml::Value::try_from(crate::output::report::ScenarioThresholds {
            min_success: Some(0.8),
            max_drop: Some(0.2),
            max_fault_rate: Some(0.02),
        })
        .unwrap();
        let mut doc = toml::Table::new();
        doc.insert("settings".into(), settings);
        doc.insert("thresholds".into(), thresholds);
        doc.insert("seed".into(), toml::Value::Integer(7));
        doc.insert("placements".into(), toml::Value::Integer(10));
        crate::base::bounds::check_sections(
            std::path::Path::new("defaults"),
            &toml::Value::Table(doc),
            SCENARIO_SECTIONS,
        )
        .unwrap();
    }
}
