//! Looking inside an episode without running it to the end: `partgrasp mjcf` writes the MuJoCo model of
//! its scene, `partgrasp render` writes what the wrist camera sees.

use std::path::Path;

use crate::base::error::{Error, Result};
use crate::episode::EpisodeSpec;
use crate::model::scene::Scene;
use crate::run::scenario::Scenario;
use crate::stage::physics::mjcf::{self, GeomOwner};
use crate::stage::sensor::SensorKind;

fn no_episode(scenario: &Scenario, filter: Option<&str>) -> Error {
    Error::invalid(
        &scenario.path,
        "episode",
        format!(
            "an episode whose id contains {:?}",
            filter.unwrap_or_default()
        ),
    )
}

/// The first episode whose id contains `filter` (the first episode when there is none).
fn find<'s>(scenario: &'s Scenario, filter: Option<&str>) -> Result<&'s EpisodeSpec> {
    match filter {
        Some(f) => scenario.specs.iter().find(|s| s.episode_id.contains(f)),
        None => scenario.specs.first(),
    }
    .ok_or_else(|| no_episode(scenario, filter))
}

/// Writes the MJCF of one episode's scene (the robot at its home configuration, the object where the
/// episode places it) to `out`; returns a one-line summary.
pub fn write_mjcf(scenario_path: &Path, episode: Option<&str>, out: &Path) -> Result<String> {
    let scenario = Scenario::load(scenario_path)?;
    let spec = find(&scenario, episode)?;
    let scene = Scene::place(
        &scenario.layout,
        &scenario.objects[&spec.object],
        spec.placement_seed,
    );
    let robot = &scenario.rigs[&spec.robot].robot;
    let model = mjcf::compile(&scene, robot, &scenario.settings.physics)?;
    std::fs::write(out, &model.xml).map_err(|source| Error::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let on_object = model
        .geoms
        .iter()
        .filter(|(_, o)| matches!(o, GeomOwner::Object { .. }))
        .count();
    Ok(format!(
        "{}: {} geoms ({on_object} on the object), {} actuators -> {}",
        spec.episode_id,
        model.geoms.len(),
        model.actuators.len(),
        out.display()
    ))
}

/// Runs the matching episodes (the first one when `episode` is None) up to their capture and writes
/// each capture under `out/<episode id>/`; returns one summary line per episode.
pub fn render(
    scenario_path: &Path,
    episode: Option<&str>,
    out: &Path,
    sensor: Option<SensorKind>,
) -> Result<Vec<String>> {
    let mut scenario = Scenario::load(scenario_path)?;
    if let Some(sensor) = sensor {
        scenario.set_sensor(sensor);
    }
    match episode {
        Some(filter) => scenario.specs.retain(|s| s.episode_id.contains(filter)),
        None => scenario.specs.truncate(1),
    }
    if scenario.specs.is_empty() {
        return Err(no_episode(&scenario, episode));
    }
    scenario.resources.capture_dir = Some(out.to_path_buf());
    scenario.resources.stop_after_capture = true;
    let mut lines = Vec::new();
    for spec in &scenario.specs {
        let record = scenario.run_one(spec)?;
        if let Some(reason) = record.failure {
            return Err(Error::EpisodeStopped {
                episode: spec.episode_id.clone(),
                reason: reason.as_str().to_string(),
                detail: record.failure_detail.unwrap_or_default(),
            });
        }
        lines.push(format!(
            "{}: {} sensor, {} cloud points -> {}",
            spec.episode_id,
            spec.sensor.name(),
            record.cloud_points,
            out.join(&spec.episode_id).display()
        ));
    }
    Ok(lines)
}
