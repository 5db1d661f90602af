//! The smoke scenario end to end: ≥ 80 % of its 15 episodes succeed with the oracle segmenter, and every
//! failure carries a reason.

mod common;

use partgrasp::scenario::Scenario;

#[test]
fn smoke_scenario_succeeds_on_at_least_80_percent() {
    let scenario = Scenario::load(&common::root().join("scenarios/smoke.toml")).unwrap();
    assert_eq!(scenario.specs.len(), 15);
    let dir = tempfile::tempdir().unwrap();
    let records = scenario
        .run(&dir.path().join("episodes.jsonl"), |_| {})
        .unwrap();
    print!("{}", partgrasp::report::table(&records));
    let successes = records.iter().filter(|r| r.success).count();
    for r in &records {
        assert_eq!(
            r.success,
            r.failure.is_none(),
            "{}: success and failure reason disagree",
            r.episode_id
        );
        if r.success {
            assert!(
                r.lifted && r.on_part && r.object_rise_m >= 0.10,
                "{} counted without a lift on the part",
                r.episode_id
            );
            assert!(r.hold_contacts_off_part == 0 && r.hold_contacts_on_part > 0);
        }
        assert_eq!(r.seg_iou, Some(1.0), "the oracle's mask is the truth");
    }
    // Every finished episode is on disk, one line each.
    let lines = std::fs::read_to_string(dir.path().join("episodes.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 15);
    assert!(successes >= 12, "only {successes}/15 succeeded");
}
