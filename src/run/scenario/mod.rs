//! Scenarios: a TOML file naming objects × prompt forms × robots × seeded placements, expanded into
//! [`EpisodeSpec`]s, and the runner that executes them in parallel while appending each finished episode
//! to `episodes.jsonl` (flushed line by line, so an interrupted run loses no finished episode).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

mod check;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use xxhash_rust::xxh3::xxh3_64;

use crate::base::error::{Error, Result};
use crate::base::math::Iso;
use crate::episode::{
    Episode, EpisodeOutput, EpisodeRecord, EpisodeResources, EpisodeSettings, EpisodeSpec, Leader,
    RobotRig,
};
use crate::model::robot::Robot;
use crate::model::scene::{Layout, ObjectSpec, Scene};
use crate::output::recording::{RecordMode, RecordTarget, RecordingContext};
pub use crate::output::report::{ScenarioThresholds, UnavailableRobot};
use crate::stage::grasp::remote::GraspKind;
use crate::stage::physics::EngineKind;
use crate::stage::segment::corrupt::CorruptionSweep;
use crate::stage::segment::{resolve_part, PromptForm, SegmenterKind};
use crate::stage::sensor::{
    back_project, DepthSensor, GroundTruth, PointCloud, SceneGeometry, SensorKind,
};

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectEntry {
    /// File stem under the objects directory.
    pub name: String,
    /// The target part (a part name or synonym of the object).
    pub part: String,
    /// The part is one the object does not have (`"spout of a mug"`): the right answer is an empty
    /// mask and no grasp, and the episode scores that (docs/scoring.md, "Absent parts").
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub absent: bool,
}

fn default_layout() -> PathBuf {
    PathBuf::from("../scenes/tabletop.toml")
}
fn default_objects_dir() -> PathBuf {
    PathBuf::from("../scenes/objects")
}
fn default_robots_dir() -> PathBuf {
    PathBuf::from("../robots")
}
fn default_forms() -> Vec<PromptForm> {
    vec![PromptForm::Part, PromptForm::PartOfObject]
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    #[serde(default)]
    description: String,
    seed: u64,
    /// Paths are relative to the scenario file.
    #[serde(default = "default_layout")]
    layout: PathBuf,
    #[serde(default = "default_objects_dir")]
    objects_dir: PathBuf,
    #[serde(default = "default_robots_dir")]
    robots_dir: PathBuf,
    robots: Vec<String>,
    /// Run robots whose `robot.toml` says `status = "experimental"` (built, below their issue's
    /// target); without this they are reported as not run, with their reason.
    #[serde(default)]
    experimental_robots: bool,
    #[serde(default)]
    segmenter: SegmenterKind,
    #[serde(default)]
    engine: EngineKind,
    /// `builtin` (default) or `remote`: a server speaking the grasp protocol (`[settings.remote_grasp]`).
    #[serde(default)]
    grasp: GraspKind,
    #[serde(default)]
    sensor: SensorKind,
    #[serde(default = "default_forms")]
    prompt_forms: Vec<PromptForm>,
    /// Seeded placements per object.
    placements: usize,
    objects: Vec<ObjectEntry>,
    #[serde(default)]
    settings: EpisodeSettings,
    #[serde(default)]
    thresholds: ScenarioThresholds,
}

/// A loaded, validated scenario with its assets.
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub path: PathBuf,
    pub seed: u64,
    pub layout: Layout,
    pub objects: BTreeMap<String, ObjectSpec>,
    pub rigs: BTreeMap<String, RobotRig>,
    pub settings: EpisodeSettings,
    /// The loaded segmenter models and where captures go (not configuration: not in the manifest).
    pub resources: EpisodeResources,
    pub specs: Vec<EpisodeSpec>,
    /// xxh3 of the scenario file's bytes.
    pub file_hash: u64,
    pub thresholds: ScenarioThresholds,
    /// Robots the scenario names whose folder says `status = "planned"` (or `"experimental"`, unless the
    /// scenario sets `experimental_robots`): reported, not silently skipped.
    pub unavailable_robots: Vec<UnavailableRobot>,
    /// Recordings to write while running (set by the caller; none by default).
    pub record: Option<RecordTarget>,
    /// Thumbnails to write while running (set by the caller; none by default).
    pub thumbnails: Option<RecordTarget>,
}

/// The two keys of a placeholder `robot.toml` (every other key is the robot's, read by `Robot::load`).
#[derive(Deserialize)]
struct RobotStatus {
    status: Option<String>,
    reason: Option<String>,
}

/// Whether a robot folder is run: its `robot.toml`'s `status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Availability {
    /// Run (also when `status` is absent).
    Available,
    /// Run only by scenarios that set `experimental_robots = true`; reported as unavailable otherwise.
    Experimental,
    /// Not run; reported with its `reason`.
    Planned,
}

impl Availability {
    /// `status` as written (None when the key is absent); None for anything else.
    pub fn parse(status: Option<&str>) -> Option<Self> {
        match status {
            None | Some("available") => Some(Availability::Available),
            Some("experimental") => Some(Availability::Experimental),
            Some("planned") => Some(Availability::Planned),
            Some(_) => None,
        }
    }
}

/// The scenario file's text: every number in its range (named with its field, so before the typed
/// parse), then the fields that must hold together. Nothing it names is loaded.
fn parse_file(text: &str, path: &Path) -> Result<ScenarioFile> {
    let file: ScenarioFile =
        crate::base::error::parse_toml_bounded(path, text, super::bounds::SCENARIO_SECTIONS)?;
    check::check_file(path, &file)?;
    Ok(file)
}

/// Whether `text` is a scenario file that [`Scenario::load`] would accept before loading what it names
/// (fuzzing).
pub fn check_text(text: &str, path: &Path) -> Result<()> {
    parse_file(text, path).map(|_| ())
}

/// The scenario's objects, each checked to have the part its entry names.
fn load_objects(
    path: &Path,
    dir: &Path,
    file: &ScenarioFile,
) -> Result<BTreeMap<String, ObjectSpec>> {
    let mut objects = BTreeMap::new();
    for (i, entry) in file.objects.iter().enumerate() {
        let object_path = dir
            .join(&file.objects_dir)
            .join(format!("{}.toml", entry.name));
        if !object_path.exists() {
            return Err(Error::invalid(
                path,
                format!("objects[{i}].name"),
                format!("an object file; {} does not exist", object_path.display()),
            ));
        }
        let object = ObjectSpec::load(&object_path)?;
        if entry.absent {
            if let Some(p) = resolve_part(&object, &entry.part) {
                return Err(Error::invalid(
                    path,
                    format!("objects[{i}].part"),
                    format!(
                        "with absent = true, a part {} does not have; `{}` names its {}",
                        entry.name, entry.part, object.parts[p].name
                    ),
                ));
            }
        } else if resolve_part(&object, &entry.part).is_none() {
            return Err(Error::invalid(
                path,
                format!("objects[{i}].part"),
                format!(
                    "a part of {} ({}), not `{}`",
                    entry.name,
                    object
                        .parts
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                    entry.part
                ),
            ));
        }
        objects.insert(entry.name.clone(), object);
    }
    Ok(objects)
}

/// The rigs of the robots that run, and the robots the scenario names that do not run yet.
fn load_rigs(
    path: &Path,
    dir: &Path,
    file: &ScenarioFile,
    layout: &Layout,
) -> Result<(BTreeMap<String, RobotRig>, Vec<UnavailableRobot>)> {
    let mut rigs = BTreeMap::new();
    let mut unavailable_robots = Vec::new();
    for (i, name) in file.robots.iter().enumerate() {
        let robot_dir = dir.join(&file.robots_dir).join(name);
        let robot_toml = robot_dir.join("robot.toml");
        if !robot_toml.exists() {
            return Err(Error::invalid(
                path,
                format!("robots[{i}]"),
                format!(
                    "a robot folder with robot.toml; {} has none",
                    robot_dir.display()
                ),
            ));
        }
        let status: RobotStatus = crate::base::error::read_toml(&robot_toml)?;
        let availability = Availability::parse(status.status.as_deref()).ok_or_else(|| {
            Error::invalid(
                &robot_toml,
                "status",
                format!(
                    "`available`, `experimental` or `planned`, not `{}`",
                    status.status.as_deref().unwrap_or_default()
                ),
            )
        })?;
        match availability {
            Availability::Available => {}
            Availability::Experimental if file.experimental_robots => {}
            Availability::Planned | Availability::Experimental => {
                unavailable_robots.push(UnavailableRobot {
                    robot: name.clone(),
                    reason: status
                        .reason
                        .unwrap_or_else(|| "not available yet".to_string()),
                });
                continue;
            }
        }
        rigs.insert(
            name.clone(),
            RobotRig::new(Robot::load(&robot_dir)?, layout)?,
        );
    }
    Ok((rigs, unavailable_robots))
}

/// Objects × robots × prompt forms × placements, with their ids and seeds.
fn expand(
    file: &ScenarioFile,
    objects: &BTreeMap<String, ObjectSpec>,
    rigs: &BTreeMap<String, RobotRig>,
) -> Vec<EpisodeSpec> {
    let mut specs = Vec::new();
    for entry in &file.objects {
        let object = &objects[&entry.name];
        for robot in file.robots.iter().filter(|r| rigs.contains_key(*r)) {
            for form in &file.prompt_forms {
                for placement in 0..file.placements {
                    let (placement_seed, episode_seed) =
                        episode_seeds(file.seed, &entry.name, robot, placement, *form);
                    specs.push(EpisodeSpec {
                        episode_id: format!(
                            "{}-{}-{}-{}-p{}",
                            entry.name,
                            entry.part.replace(' ', "_"),
                            robot,
                            form.label(),
                            placement
                        ),
                        scenario: file.name.clone(),
                        object: entry.name.clone(),
                        part: entry.part.clone(),
                        prompt: form.render(&entry.part, &object.name.replace('_', " ")),
                        prompt_form: *form,
                        robot: robot.clone(),
                        engine: file.engine,
                        segmenter: file.segmenter,
                        sensor: file.sensor,
                        placement,
                        placement_seed,
                        seed: episode_seed,
                        plan_from: None,
                        corruption: None,
                        absent_part: entry.absent,
                        grasp: file.grasp,
                    });
                }
            }
        }
    }
    super::sweep::expand(specs, &file.settings.corruption)
}

/// Stable 64-bit seed from a tuple of fields (xxh3 of their bytes, `\0`-separated).
pub fn derive_seed(parts: &[&str]) -> u64 {
    xxh3_64(parts.join("\0").as_bytes())
}

/// An episode's (placement seed, episode seed) from the scenario's seed: the placement seed is shared
/// by every robot and prompt form of the same object and placement.
pub fn episode_seeds(
    scenario_seed: u64,
    object: &str,
    robot: &str,
    placement: usize,
    form: PromptForm,
) -> (u64, u64) {
    let (seed, p) = (scenario_seed.to_string(), placement.to_string());
    (
        derive_seed(&[&seed, object, &p]),
        derive_seed(&[&seed, object, robot, &p, form.label()]),
    )
}

impl Scenario {
    pub fn load(path: &Path) -> Result<Self> {
        let mut scenario = Self::load_inner(path)?;
        scenario.load_models()?;
        Ok(scenario)
    }

    fn load_inner(path: &Path) -> Result<Self> {
        let text = crate::base::error::read_input(path)?;
        let file = parse_file(&text, path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let layout = Layout::load(&dir.join(&file.layout))?;
        let objects = load_objects(path, dir, &file)?;
        let (rigs, unavailable_robots) = load_rigs(path, dir, &file, &layout)?;
        let specs = expand(&file, &objects, &rigs);
        Ok(Scenario {
            name: file.name,
            description: file.description,
            path: path.to_path_buf(),
            seed: file.seed,
            layout,
            objects,
            rigs,
            settings: file.settings,
            resources: EpisodeResources::default(),
            specs,
            file_hash: xxh3_64(text.as_bytes()),
            thresholds: file.thresholds,
            unavailable_robots,
            record: None,
            thumbnails: None,
        })
    }

    /// As [`load`](Self::load), without loading any segmenter model (for reading its episodes' prompts).
    pub fn load_without_models(path: &Path) -> Result<Self> {
        Self::load_inner(path)
    }

    /// Loads the learned segmenters the episodes ask for (once; shared by every episode).
    fn load_models(&mut self) -> Result<()> {
        let wants_native = self
            .specs
            .iter()
            .any(|s| s.segmenter == SegmenterKind::Native);
        if wants_native && self.resources.models.native.is_none() {
            let seg = crate::stage::segment::unipart::NativeSegmenter::load(
                &crate::stage::segment::unipart::default_model_dir(),
            )?;
            self.resources.models.native = Some(std::sync::Arc::new(seg));
        }
        let wants_remote = self
            .specs
            .iter()
            .any(|s| s.segmenter == SegmenterKind::Remote);
        if wants_remote && self.resources.models.remote.is_none() {
            self.settings
                .remote_segmenter
                .validate()
                .map_err(|(f, e)| {
                    Error::invalid(&self.path, format!("settings.remote_segmenter.{f}"), e)
                })?;
            self.resources.models.remote = Some(std::sync::Arc::new(
                crate::stage::segment::remote::RemoteSegmenter::new(
                    self.settings.remote_segmenter.clone(),
                ),
            ));
        }
        Ok(())
    }

    /// Runs every episode with segmenter `segmenter` instead of the file's (`--segmenter`).
    pub fn set_segmenter(&mut self, segmenter: SegmenterKind) -> Result<()> {
        let sweep = &self.settings.corruption;
        super::sweep::check_segmenter(&self.path, "--segmenter", sweep, segmenter)?;
        for spec in &mut self.specs {
            spec.segmenter = segmenter;
        }
        self.load_models()
    }

    /// xxh3 of every input file the episodes depend on: the scenario, the layout, each object file and
    /// every file in each robot's folder (URDF, robot.toml). A run's manifest records them, so a replay can
    /// tell when an input changed.
    pub fn asset_hashes(&self) -> Result<BTreeMap<String, String>> {
        let mut files: Vec<PathBuf> = vec![self.path.clone(), self.layout.source.clone()];
        files.extend(
            self.objects
                .values()
                .flat_map(|o| o.asset_files.iter().cloned()),
        );
        for rig in self.rigs.values() {
            let dir = &rig.robot.dir;
            let entries = std::fs::read_dir(dir).map_err(|source| Error::Io {
                path: dir.clone(),
                source,
            })?;
            let mut in_dir: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file())
                .collect();
            in_dir.sort();
            files.extend(in_dir);
        }
        // A learned segmenter's outputs depend on its weights, config and stored prompt embeddings.
        if let Some(native) = &self.resources.models.native {
            for f in ["config.toml", "weights.safetensors", "prompts.safetensors"] {
                let p = native.dir().join(f);
                if p.is_file() {
                    files.push(p);
                }
            }
        }
        files
            .into_iter()
            .map(|f| {
                let bytes = std::fs::read(&f).map_err(|source| Error::Io {
                    path: f.clone(),
                    source,
                })?;
                Ok((f.display().to_string(), format!("{:016x}", xxh3_64(&bytes))))
            })
            .collect()
    }

    /// An episode on an engine this build lacks (from the scenario's `engine` or `--engine`) is a run
    /// error before any episode runs, not a fault of each.
    pub fn ensure_engines(&self) -> Result<()> {
        match self.specs.iter().find(|s| !s.engine.available()) {
            Some(spec) => Err(Error::NotInThisBuild {
                message: format!(
                    "{}: engine {}: {}",
                    self.path.display(),
                    spec.engine.name(),
                    EngineKind::MUJOCO_MISSING
                ),
            }),
            None => Ok(()),
        }
    }

    /// Sweeps `sweep` instead of the file's `[settings.corruption]` (`--corrupt`).
    pub fn set_corruption(&mut self, sweep: CorruptionSweep) -> Result<()> {
        sweep
            .validate()
            .map_err(|(field, expected)| Error::invalid(&self.path, field, expected))?;
        for spec in &self.specs {
            super::sweep::check_segmenter(&self.path, "--corrupt", &sweep, spec.segmenter)?;
        }
        self.specs = super::sweep::expand(super::sweep::base_of(&self.specs), &sweep);
        self.settings.corruption = sweep;
        Ok(())
    }

    /// Takes every episode's grasps from `grasp` instead of the file's (`--grasp`).
    pub fn set_grasp(&mut self, grasp: GraspKind) -> Result<()> {
        if grasp == GraspKind::Remote {
            self.settings.remote_grasp.validate().map_err(|(f, e)| {
                Error::invalid(&self.path, format!("settings.remote_grasp.{f}"), e)
            })?;
        }
        for spec in &mut self.specs {
            spec.grasp = grasp;
        }
        Ok(())
    }

    /// Runs every episode on `engine` instead of the file's.
    pub fn set_engine(&mut self, engine: EngineKind) {
        for spec in &mut self.specs {
            spec.engine = engine;
        }
    }

    /// Runs every episode with depth model `sensor` instead of the file's (ablations).
    pub fn set_sensor(&mut self, sensor: SensorKind) {
        for spec in &mut self.specs {
            spec.sensor = sensor;
        }
    }

    /// What `robot`'s wrist camera sees of `object` placed by `placement_seed`, through `sensor`, with
    /// the robot at its observation pose and no physics run: the cloud as an episode back-projects
    /// it, its ground truth, and world_from_camera. For benches and tests of the stages after capture.
    pub fn observe_still(
        &self,
        robot: &str,
        object: &str,
        placement_seed: u64,
        sensor: &dyn DepthSensor,
    ) -> Result<(PointCloud, GroundTruth, Iso)> {
        let unknown = |field: &str, name: &str, known: Vec<&String>| Error::InvalidField {
            path: self.path.clone(),
            field: field.to_string(),
            expected: format!("one of {known:?}, not `{name}`"),
        };
        let rig = self
            .rigs
            .get(robot)
            .ok_or_else(|| unknown("robots", robot, self.rigs.keys().collect()))?;
        let spec = self
            .objects
            .get(object)
            .ok_or_else(|| unknown("objects", object, self.objects.keys().collect()))?;
        let scene = Scene::place(&self.layout, spec, placement_seed);
        let links = rig.robot.world_link_poses(&rig.observe_q);
        let world_from_camera = links[rig.robot.camera_link];
        let geometry = SceneGeometry::new(&scene, &scene.world_from_object, &rig.robot, &links);
        let (frame, labels) = sensor.capture(&geometry, &world_from_camera, 0);
        let (cloud, truth) = back_project(
            &frame,
            &labels,
            &world_from_camera,
            self.layout.table.top_height,
            self.layout.workspace.center_xy,
            &self.settings.cloud,
        );
        Ok((cloud, truth, world_from_camera))
    }

    pub fn run_one(&self, spec: &EpisodeSpec) -> Result<EpisodeRecord> {
        self.episode(spec).run()
    }

    /// `spec` with everything it runs in.
    pub fn episode<'s>(&'s self, spec: &'s EpisodeSpec) -> Episode<'s> {
        Episode {
            spec,
            rig: &self.rigs[&spec.robot],
            layout: &self.layout,
            object: &self.objects[&spec.object],
            settings: &self.settings,
            resources: &self.resources,
        }
    }

    /// Runs one episode and, when `target` asks for it, writes its recording to
    /// `<target.dir>/<episode id>.rrd` (returned with the record). An episode that follows another
    /// (`plan_from`, `--engine both`) first re-runs its leader, untraced, for the grasp plan.
    pub fn run_one_recorded(
        &self,
        spec: &EpisodeSpec,
        target: Option<&RecordTarget>,
    ) -> Result<(EpisodeRecord, Option<PathBuf>)> {
        let leader_out = match &spec.plan_from {
            None => None,
            Some(id) => {
                let leader = self
                    .specs
                    .iter()
                    .find(|s| &s.episode_id == id)
                    .ok_or_else(|| {
                        Error::invalid(
                            &self.path,
                            "plan_from",
                            format!("{} follows {id}, which the scenario lacks", spec.episode_id),
                        )
                    })?;
                Some(self.run_spec(leader, None, None)?.0)
            }
        };
        let leader = leader_out.as_ref().map(|o| Leader {
            record: &o.record,
            grasp: o.grasp.as_ref(),
        });
        let (out, path) = self.run_spec(spec, target, leader.as_ref())?;
        Ok((out.record, path))
    }

    /// One episode (following `leader` if given), with its recording written when `target` wants it.
    fn run_spec(
        &self,
        spec: &EpisodeSpec,
        target: Option<&RecordTarget>,
        leader: Option<&Leader>,
    ) -> Result<(EpisodeOutput, Option<PathBuf>)> {
        let wants = |t: Option<&RecordTarget>| t.is_some_and(|t| t.mode != RecordMode::None);
        let traced = wants(target) || wants(self.thumbnails.as_ref());
        let object = &self.objects[&spec.object];
        let rig = &self.rigs[&spec.robot];
        let mut out = self.episode(spec).run_following(traced, leader)?;
        if let (Some(thumbs), Some(trace)) = (&self.thumbnails, &out.trace) {
            if thumbs.mode.wants(&out.record) {
                let path = thumbs.dir.join(format!("{}.png", spec.episode_id));
                crate::output::thumbnail::write(&path, trace)?;
            }
        }
        let (Some(target), Some(trace)) = (target, out.trace.take()) else {
            return Ok((out, None));
        };
        if !target.mode.wants(&out.record) {
            return Ok((out, None));
        }
        std::fs::create_dir_all(&target.dir).map_err(|source| Error::Write {
            path: target.dir.clone(),
            source,
        })?;
        let path = target.dir.join(format!("{}.rrd", spec.episode_id));
        // The episode's scene, rebuilt: placement is a pure function of the seed.
        let scene = Scene::place(&self.layout, object, spec.placement_seed);
        crate::output::recording::write(
            &path,
            &out.record,
            &trace,
            &RecordingContext {
                scene: &scene,
                robot: &rig.robot,
                hand: &rig.hand,
                target_part: resolve_part(object, &spec.part),
            },
        )?;
        Ok((out, Some(path)))
    }

    /// Keeps the episodes whose id contains `filter` (`--only`), and the episodes they follow: a MuJoCo
    /// episode of an `--engine both` run executes its rapier leader's plan, so the leader runs too.
    pub fn retain_matching(&mut self, filter: &str) {
        let leaders: std::collections::BTreeSet<String> = self
            .specs
            .iter()
            .filter(|s| s.episode_id.contains(filter))
            .filter_map(|s| s.plan_from.clone())
            .collect();
        self.specs
            .retain(|s| s.episode_id.contains(filter) || leaders.contains(&s.episode_id));
    }

    /// Every episode runs twice from the same scene: on rapier, then on MuJoCo executing the grasp plan
    /// the rapier episode made (perception and planning are not repeated, so only physics differs).
    /// Ids get an `-rapier` / `-mujoco` suffix.
    pub fn run_on_both_engines(&mut self) {
        let mut specs = Vec::with_capacity(self.specs.len() * 2);
        for spec in self.specs.drain(..) {
            let mut first = spec.clone();
            first.engine = EngineKind::Rapier;
            first.episode_id = format!("{}-rapier", spec.episode_id);
            let mut second = spec;
            second.engine = EngineKind::Mujoco;
            second.plan_from = Some(first.episode_id.clone());
            second.episode_id = format!("{}-mujoco", second.episode_id);
            specs.push(first);
            specs.push(second);
        }
        self.specs = specs;
    }

    /// Runs every episode (in parallel on the current rayon pool), appending each finished record to
    /// `episodes` as one flushed JSON line. `on_done` is called after each episode (progress display).
    /// Returns the records in scenario order.
    pub fn run(
        &self,
        episodes: &Path,
        on_done: impl Fn(&EpisodeRecord) + Sync,
    ) -> Result<Vec<EpisodeRecord>> {
        // A run directory holds one run: never append to someone else's episodes.
        let file = std::fs::OpenOptions::new()
            .create_new(true)
            .write(true)
            .open(episodes)
            .map_err(|source| Error::Write {
                path: episodes.to_path_buf(),
                source,
            })?;
        self.run_into(file, episodes, &BTreeMap::new(), on_done)
    }

    /// Continues an interrupted run: keeps the finished records in `episodes` (a last line cut short by a
    /// kill is dropped from the file), runs only the episodes not among them, appending. Returns every
    /// record in scenario order, the earlier ones as they were written.
    pub fn resume(
        &self,
        episodes: &Path,
        on_done: impl Fn(&EpisodeRecord) + Sync,
    ) -> Result<Vec<EpisodeRecord>> {
        let text = crate::base::error::read_text(episodes)?;
        let finished: BTreeMap<String, EpisodeRecord> =
            crate::output::report::parse_episodes(episodes, &text)?
                .into_iter()
                .map(|r| (r.episode_id.clone(), r))
                .collect();
        let complete = text.rfind('\n').map_or(0, |i| i + 1);
        let write_err = |source| Error::Write {
            path: episodes.to_path_buf(),
            source,
        };
        if complete != text.len() {
            std::fs::write(episodes, &text[..complete]).map_err(write_err)?;
        }
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(episodes)
            .map_err(write_err)?;
        self.run_into(file, episodes, &finished, on_done)
    }

    fn run_into(
        &self,
        file: std::fs::File,
        episodes: &Path,
        finished: &BTreeMap<String, EpisodeRecord>,
        on_done: impl Fn(&EpisodeRecord) + Sync,
    ) -> Result<Vec<EpisodeRecord>> {
        let writer = Mutex::new(std::io::BufWriter::new(file));
        let write = |rec: &EpisodeRecord| -> Result<()> {
            let line = serde_json::to_string(rec).map_err(|e| Error::Write {
                path: episodes.to_path_buf(),
                source: std::io::Error::other(e),
            })?;
            let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
            writeln!(w, "{line}")
                .and_then(|_| w.flush())
                .map_err(|source| Error::Write {
                    path: episodes.to_path_buf(),
                    source,
                })?;
            drop(w);
            on_done(rec);
            Ok(())
        };
        // A task per leading episode; the episodes that follow it (same scene on another engine) run
        // in the same task, after it, with its grasp plan.
        let leaders: Vec<&EpisodeSpec> = self
            .specs
            .iter()
            .filter(|s| s.plan_from.is_none())
            .collect();
        // After a run error (a full disk, an unwritable capture) no further episode starts: its
        // result could not be kept. Episodes already running finish; every finished one is on disk.
        let stopped = std::sync::atomic::AtomicBool::new(false);
        let groups: Vec<Result<Vec<EpisodeRecord>>> = leaders
            .par_iter()
            .map(|spec| {
                if stopped.load(std::sync::atomic::Ordering::Relaxed) {
                    return Ok(Vec::new());
                }
                let group = self.run_group(spec, finished, &write);
                if group.is_err() {
                    stopped.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                group
            })
            .collect();

        let mut by_id = BTreeMap::new();
        for group in groups {
            for rec in group? {
                by_id.insert(rec.episode_id.clone(), rec);
            }
        }
        Ok(self
            .specs
            .iter()
            .filter_map(|s| by_id.remove(&s.episode_id))
            .collect())
    }

    /// One leading episode and the episodes that follow it (the same scene on another engine), run in
    /// order; each finished record is handed to `write` as it finishes.
    fn run_group(
        &self,
        spec: &EpisodeSpec,
        finished: &BTreeMap<String, EpisodeRecord>,
        write: &(impl Fn(&EpisodeRecord) -> Result<()> + Sync),
    ) -> Result<Vec<EpisodeRecord>> {
        let followers: Vec<&EpisodeSpec> = self
            .specs
            .iter()
            .filter(|s| s.plan_from.as_deref() == Some(spec.episode_id.as_str()))
            .collect();
        let pending: Vec<&&EpisodeSpec> = followers
            .iter()
            .filter(|f| !finished.contains_key(&f.episode_id))
            .collect();
        let mut out = Vec::with_capacity(1 + followers.len());
        let lead = match finished.get(&spec.episode_id) {
            Some(done) if pending.is_empty() => {
                out.push(done.clone());
                None
            }
            Some(done) => {
                // Finished, but a follower is not: run it again (deterministic) for its plan.
                out.push(done.clone());
                Some(self.run_spec(spec, None, None)?.0)
            }
            None => {
                let (o, _) = self.run_spec(spec, self.record.as_ref(), None)?;
                write(&o.record)?;
                out.push(o.record.clone());
                Some(o)
            }
        };
        for f in &followers {
            if let Some(done) = finished.get(&f.episode_id) {
                out.push(done.clone());
                continue;
            }
            let Some(lead) = &lead else { continue };
            let leader = Leader {
                record: &lead.record,
                grasp: lead.grasp.as_ref(),
            };
            let (o, _) = self.run_spec(f, self.record.as_ref(), Some(&leader))?;
            write(&o.record)?;
            out.push(o.record);
        }
        Ok(out)
    }
}
