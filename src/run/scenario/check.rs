//! What a scenario file must hold before anything is loaded from it: a safe name, distinct entries,
//! a bounded episode count, fractions that are fractions, a sweep that means something.

use std::path::Path;

use super::ScenarioFile;
use crate::base::error::{Error, Result};

/// What the scenario file must hold before anything is loaded from it.
pub(super) fn check_file(path: &Path, file: &ScenarioFile) -> Result<()> {
    // The name is the run's folder under `--runs`: `../x` would write outside it, `` into it.
    let safe = |c: char| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.');
    if file.name.is_empty()
        || file.name.len() > 64
        || file.name.starts_with('.')
        || !file.name.chars().all(safe)
    {
        return Err(Error::invalid(
            path,
            "name",
            format!(
                "1-64 characters of A-Z a-z 0-9 _ - . not starting with `.` (it names the run's \
                 folder), not {:?}",
                file.name
            ),
        ));
    }
    check_distinct(path, file)?;
    if file.robots.is_empty() {
        return Err(Error::invalid(
            path,
            "robots",
            "at least one robot (a folder under robots_dir)",
        ));
    }
    if file.placements == 0 {
        return Err(Error::invalid(
            path,
            "placements",
            "a positive number of seeded placements",
        ));
    }
    if file.prompt_forms.is_empty() {
        return Err(Error::invalid(
            path,
            "prompt_forms",
            "at least one of \"{part}\", \"{part} of a {object}\"",
        ));
    }
    if file.objects.is_empty() {
        return Err(Error::invalid(
            path,
            "objects",
            "at least one [[objects]] entry",
        ));
    }
    let sweep = &file.settings.corruption;
    let conditions = sweep.conditions().len() + usize::from(sweep.baseline || sweep.is_empty());
    let episodes = [
        file.objects.len(),
        file.robots.len(),
        file.prompt_forms.len(),
        file.placements,
        conditions,
    ]
    .iter()
    .try_fold(1usize, |n, &k| n.checked_mul(k));
    if episodes.is_none_or(|n| n > crate::run::bounds::MAX_EPISODES) {
        return Err(Error::invalid(
            path,
            "placements",
            format!(
                "objects × robots × prompt forms × placements (× corruptions) at most {} episodes",
                crate::run::bounds::MAX_EPISODES
            ),
        ));
    }
    for (field, v) in [
        ("thresholds.min_success", file.thresholds.min_success),
        ("thresholds.max_drop", file.thresholds.max_drop),
        ("thresholds.max_fault_rate", file.thresholds.max_fault_rate),
    ] {
        if v.is_some_and(|v| !(0.0..=1.0).contains(&v)) {
            return Err(Error::invalid(path, field, "a fraction between 0 and 1"));
        }
    }
    file.settings
        .sensor
        .validate()
        .map_err(|(field, expected)| Error::invalid(path, field, expected))?;
    file.settings
        .dexterous
        .validate()
        .map_err(|(field, expected)| Error::invalid(path, format!("settings.{field}"), expected))?;
    let sweep = &file.settings.corruption;
    sweep
        .validate()
        .map_err(|(field, expected)| Error::invalid(path, format!("settings.{field}"), expected))?;
    if file.grasp == crate::stage::grasp::remote::GraspKind::Remote {
        file.settings
            .remote_grasp
            .validate()
            .map_err(|(f, e)| Error::invalid(path, format!("settings.remote_grasp.{f}"), e))?;
    }
    crate::run::sweep::check_segmenter(path, "settings.corruption", sweep, file.segmenter)?;
    Ok(())
}

/// Each object × part, robot and prompt form at most once: a repeat would run its episodes twice under
/// the same ids and count them once.
fn check_distinct(path: &Path, file: &ScenarioFile) -> Result<()> {
    let twice = |field: String, what: String| {
        Err(Error::invalid(
            path,
            field,
            format!("each entry once; {what} is listed twice"),
        ))
    };
    let mut objects = std::collections::BTreeSet::new();
    for (i, o) in file.objects.iter().enumerate() {
        if !objects.insert((&o.name, &o.part)) {
            return twice(format!("objects[{i}]"), format!("{} / {}", o.name, o.part));
        }
    }
    for (i, r) in file.robots.iter().enumerate() {
        if file.robots[..i].contains(r) {
            return twice(format!("robots[{i}]"), format!("`{r}`"));
        }
    }
    for (i, f) in file.prompt_forms.iter().enumerate() {
        if file.prompt_forms[..i].contains(f) {
            return twice(format!("prompt_forms[{i}]"), format!("{:?}", f.label()));
        }
    }
    Ok(())
}
