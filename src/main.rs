//! The `partgrasp` command line.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use partgrasp::physics::validate::{self, Bench};
use partgrasp::physics::{EngineKind, PhysicsSettings};
use partgrasp::record::{RecordMode, RecordTarget};
use partgrasp::report::{self, compare};
use partgrasp::robot::Robot;
use partgrasp::scenario::Scenario;
use partgrasp::scene::{Layout, ObjectSpec};
use partgrasp::sensor::validate as sensor_validate;
use partgrasp::sensor::SensorKind;

#[derive(Parser)]
#[command(
    name = "partgrasp",
    version,
    about = "Simulation-in-the-loop grasp testbed for language-grounded part segmenters"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run every episode of a scenario and write runs/<scenario>/<timestamp>/episodes.jsonl.
    Run(Box<RunArgs>),
    /// Run the sensor validation scenes (planes, bar before a wall) on both D415 models at 1280×720 and
    /// print predicted vs measured. Exits non-zero if any check fails.
    ValidateSensor {
        /// Noise seed.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Print the checks as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write what the wrist camera sees in matching episodes (the episode stops after the capture):
    /// `<out>/<episode id>/{depth.png, cloud.ply, view.ply, camera.json}` and, for active stereo, the IR
    /// pair.
    Render {
        /// Scenario TOML.
        scenario: PathBuf,
        /// Episodes whose id contains this text (default: the first episode).
        #[arg(long)]
        episode: Option<String>,
        /// Output folder.
        #[arg(long, default_value = "renders")]
        out: PathBuf,
        /// Depth model instead of the scenario's.
        #[arg(long, value_enum)]
        sensor: Option<SensorArg>,
    },
    /// Write the MuJoCo model (MJCF) of an episode's scene, as the `mujoco` engine compiles it: open it in
    /// MuJoCo's `simulate` to inspect bodies, geoms, actuators and contact pairs. Needs no MuJoCo.
    Mjcf {
        /// Scenario TOML.
        scenario: PathBuf,
        /// The episode whose scene to write (an id or a part of one; default: the first episode).
        #[arg(long)]
        episode: Option<String>,
        /// Output file.
        #[arg(long, default_value = "scene.xml")]
        out: PathBuf,
    },
    /// The native segmenter: render its data set, train it, evaluate it.
    Segmenter {
        #[command(subcommand)]
        command: SegmenterCommand,
    },
    /// Serve the native segmenter over partgrasp's HTTP protocol (docs/segmenter-protocol.md).
    ServeSegmenter {
        /// Model directory.
        #[arg(long, default_value = "models/unipart-small")]
        model: PathBuf,
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1:8765")]
        listen: String,
    },
    /// The object library: list, show (PNG colored by part), generate from the category generators.
    Objects {
        #[command(subcommand)]
        command: ObjectsCommand,
    },
    /// Re-run one finished episode of a run from its manifest and check that it reproduces the
    /// recorded result bit for bit (timings aside). Fails if any input file changed since the run.
    Replay {
        /// Run directory.
        run: PathBuf,
        /// The episode's id (as in episodes.jsonl).
        episode: String,
        /// Also write the replayed episode's Rerun recording to <run dir>/replays/<episode id>.rrd
        /// (needs the `rerun` feature).
        #[arg(long)]
        record: bool,
    },
    /// Rewrite a run's report.json and report.md from its episodes.jsonl, and print the table.
    Report {
        /// Run directory (holding episodes.jsonl).
        run: PathBuf,
    },
    /// Compare a candidate run with a baseline: per object × robot, the change in success with a
    /// two-sided Fisher exact test (Holm-corrected). Exits 1 when any regression is found.
    Compare {
        /// Baseline: a run directory or its report.json.
        baseline: PathBuf,
        /// Candidate: a run directory or its report.json.
        candidate: PathBuf,
        /// Significance level after Holm's correction.
        #[arg(long, default_value_t = 0.05)]
        alpha: f64,
        /// Also a regression: a drop in success rate larger than this (0–1), significant or not.
        #[arg(long)]
        max_drop: Option<f64>,
        /// Also a regression: a candidate success rate below this (0–1).
        #[arg(long)]
        min_success: Option<f64>,
        /// Write JUnit XML here (one test case per object × robot).
        #[arg(long)]
        junit: Option<PathBuf>,
        /// Write the Markdown summary here (it is printed either way).
        #[arg(long)]
        markdown: Option<PathBuf>,
        /// Print the comparison as JSON instead of Markdown.
        #[arg(long)]
        json: bool,
    },
    /// Run the physics validation scenes (closed-form predictions vs what the engine does) and print
    /// the predicted/measured table. Exits non-zero if any check fails.
    ValidatePhysics {
        /// Physics engine to validate.
        #[arg(long, value_enum, default_value = "rapier")]
        engine: EngineArg,
        /// Robot folder (a parallel-jaw arm).
        #[arg(long, default_value = "robots/franka_panda")]
        robot: PathBuf,
        /// Table layout.
        #[arg(long, default_value = "scenes/tabletop.toml")]
        layout: PathBuf,
        /// Objects for the rest test (default: every object in scenes/objects).
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Print the checks as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `partgrasp objects …`: the object library.
#[derive(Subcommand)]
enum ObjectsCommand {
    /// List the objects in a folder: category, parts, mass and size.
    List {
        #[arg(long, default_value = "scenes/objects")]
        dir: PathBuf,
    },
    /// Write a PNG of an object colored by part (three views), and print the color legend.
    Show {
        /// An object name (a file stem in --dir), or a path to an object TOML.
        object: String,
        #[arg(long, default_value = "scenes/objects")]
        dir: PathBuf,
        /// Output PNG (default: <object>.png).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Write object files from the category generators: the reference instance, or a seeded variant.
    Generate {
        /// Categories (default: all 20 reference objects).
        names: Vec<String>,
        /// Draw a variant with this seed instead of the reference instance.
        #[arg(long)]
        seed: Option<u64>,
        /// Output folder.
        #[arg(long, default_value = "scenes/objects")]
        out: PathBuf,
        /// Write nothing; fail if a file in --out differs from what the generator makes.
        #[arg(long)]
        check: bool,
    },
}

/// `partgrasp segmenter …`: the native UniPart-style model.
#[derive(Subcommand)]
enum SegmenterCommand {
    /// Render the data engine's shards (train, held-out instances, held-out categories) into --data.
    Data {
        /// Training config (its `[data]` table).
        #[arg(long, default_value = "models/unipart-small/train.toml")]
        config: PathBuf,
        #[arg(long, default_value = "data/unipart")]
        data: PathBuf,
        #[arg(long, default_value = "scenes/tabletop.toml")]
        layout: PathBuf,
    },
    /// Train (rendering the data first if --data lacks it) and write the model directory to --out.
    /// Resumes from <out>/checkpoint when one is there.
    Train {
        #[arg(long, default_value = "models/unipart-small/train.toml")]
        config: PathBuf,
        #[arg(long, default_value = "data/unipart")]
        data: PathBuf,
        #[arg(long, default_value = "models/unipart-small")]
        out: PathBuf,
        #[arg(long, default_value = "scenes/tabletop.toml")]
        layout: PathBuf,
        /// Scenario files whose prompts are embedded into the model (offline runs).
        #[arg(long, default_values = ["scenarios/grasp20.toml", "scenarios/grasp20-quick.toml", "scenarios/smoke.toml", "scenarios/shadow-quick.toml"])]
        scenarios: Vec<PathBuf>,
        /// Threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// The paper's metric (mean IoU per cloud over its parts, averaged) on the held-out splits, for the
    /// model, the oracle and the whole-object baseline; prints Markdown (or JSON).
    Eval {
        /// Model directory.
        #[arg(long, default_value = "models/unipart-small")]
        model: PathBuf,
        #[arg(long, default_value = "data/unipart")]
        data: PathBuf,
        /// Training config (to render the data if --data lacks it).
        #[arg(long, default_value = "models/unipart-small/train.toml")]
        config: PathBuf,
        #[arg(long, default_value = "scenes/tabletop.toml")]
        layout: PathBuf,
        #[arg(long)]
        json: bool,
    },
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario TOML (e.g. scenarios/smoke.toml); not needed with --resume.
    #[arg(required_unless_present = "resume")]
    scenario: Option<PathBuf>,
    /// Continue an interrupted run in this directory: its manifest names the scenario (whose hash must
    /// still match) and the options it ran with; finished episodes are kept, the rest are run.
    #[arg(long, conflicts_with_all = ["out", "only", "sensor", "segmenter", "captures", "engine", "record"])]
    resume: Option<PathBuf>,
    /// Parent folder of run directories.
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Exact run directory to write (overrides --runs).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Run only episodes whose id contains this text.
    #[arg(long)]
    only: Option<String>,
    /// Depth model instead of the scenario's (an ablation without editing the file).
    #[arg(long, value_enum)]
    sensor: Option<SensorArg>,
    /// Segmenter instead of the scenario's: `native` (the shipped model), `oracle` (ground truth) or
    /// `remote` (the HTTP server in the scenario's `[settings.remote_segmenter]`).
    #[arg(long, value_enum)]
    segmenter: Option<SegmenterArg>,
    /// Also write every episode's capture to <run dir>/captures/<episode id>/.
    #[arg(long)]
    captures: bool,
    /// Physics engine instead of the scenario's. `both` runs every episode on rapier, then the same
    /// grasp plan on MuJoCo, and the report adds an agreement table (MuJoCo needs the default `mujoco` feature).
    #[arg(long, value_enum)]
    engine: Option<RunEngineArg>,
    /// Rerun recordings: `failed` (default in builds with the `rerun` feature) writes
    /// <run dir>/failures/<episode id>.rrd for each episode that did not succeed, `all` writes every
    /// episode to <run dir>/recordings/, `none` writes nothing (the only mode without the feature).
    #[arg(long, value_enum)]
    record: Option<RecordArg>,
    /// No progress bar or table.
    #[arg(long)]
    quiet: bool,
    /// Print the per-object summary as JSON instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum RunEngineArg {
    Rapier,
    Mujoco,
    Both,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum RecordArg {
    All,
    Failed,
    None,
}

impl From<RecordArg> for RecordMode {
    fn from(r: RecordArg) -> Self {
        match r {
            RecordArg::All => RecordMode::All,
            RecordArg::Failed => RecordMode::Failed,
            RecordArg::None => RecordMode::None,
        }
    }
}

/// Where a run's recordings go, or None: `--record none`, or no `--record` in a build without Rerun.
fn record_target(dir: &Path, record: Option<RecordArg>) -> Result<Option<RecordTarget>> {
    let mode: RecordMode = match record {
        Some(r) => r.into(),
        None if partgrasp::record::AVAILABLE => RecordMode::Failed,
        None => RecordMode::None,
    };
    if mode != RecordMode::None && !partgrasp::record::AVAILABLE {
        anyhow::bail!(
            "--record needs Rerun support: build with `cargo run --release --features rerun -- …`"
        );
    }
    Ok(match mode {
        RecordMode::None => None,
        RecordMode::Failed => Some(RecordTarget {
            mode,
            dir: dir.join("failures"),
        }),
        RecordMode::All => Some(RecordTarget {
            mode,
            dir: dir.join("recordings"),
        }),
    })
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SegmenterArg {
    Native,
    Oracle,
    Remote,
}

impl From<SegmenterArg> for partgrasp::segment::SegmenterKind {
    fn from(s: SegmenterArg) -> Self {
        match s {
            SegmenterArg::Native => Self::Native,
            SegmenterArg::Oracle => Self::Oracle,
            SegmenterArg::Remote => Self::Remote,
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SensorArg {
    Ideal,
    Analytic,
    ActiveStereo,
}

impl From<SensorArg> for SensorKind {
    fn from(s: SensorArg) -> Self {
        match s {
            SensorArg::Ideal => SensorKind::Ideal,
            SensorArg::Analytic => SensorKind::Analytic,
            SensorArg::ActiveStereo => SensorKind::ActiveStereo,
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum EngineArg {
    Rapier,
    /// MuJoCo 3.17 (the default; absent from a `--no-default-features` build).
    Mujoco,
}

impl From<EngineArg> for EngineKind {
    fn from(e: EngineArg) -> Self {
        match e {
            EngineArg::Rapier => EngineKind::Rapier,
            EngineArg::Mujoco => EngineKind::Mujoco,
        }
    }
}

fn validate_physics(
    engine: EngineArg,
    robot: &Path,
    layout: &Path,
    objects: Option<PathBuf>,
    json: bool,
) -> Result<()> {
    let robot = Robot::load(robot).with_context(|| format!("loading robot {}", robot.display()))?;
    let layout =
        Layout::load(layout).with_context(|| format!("loading layout {}", layout.display()))?;
    let dir = objects.unwrap_or_else(|| PathBuf::from("scenes/objects"));
    let paths = object_files(&dir)?;
    let objects = paths
        .iter()
        .map(|p| ObjectSpec::load(p).with_context(|| format!("loading object {}", p.display())))
        .collect::<Result<Vec<_>>>()?;
    let bench = Bench {
        engine: engine.into(),
        settings: PhysicsSettings::default(),
        robot: &robot,
        layout: &layout,
    };
    let checks = bench.all(&objects)?;
    // Shown, not counted: the default table is softer than this scene allows (a known limitation,
    // `PhysicsSettings::fixed_contact_natural_frequency`).
    let known_limitations = [bench.table_stiffness()?];
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "checks": checks,
                "known_limitations": known_limitations,
            }))?
        );
    } else {
        print!("{}", validate::table(&checks));
        println!("known limitation, not counted:");
        print!("{}", validate::table(&known_limitations));
    }
    let failed = checks.iter().filter(|c| !c.pass).count();
    if failed > 0 {
        anyhow::bail!("{failed} physics validation checks failed");
    }
    Ok(())
}

fn objects(command: ObjectsCommand) -> Result<()> {
    use partgrasp::scene::library::{self, Variant};
    match command {
        ObjectsCommand::List { dir } => {
            println!(
                "| object | category | parts | mass (g) | size x × y × z (mm) |\n|---|---|---|---:|---|"
            );
            for path in object_files(&dir)? {
                let o = ObjectSpec::load(&path)?;
                let (lo, hi) = o.aabb(&o.rest_rotation);
                let d = (hi - lo) * 1e3;
                let parts: Vec<&str> = o.parts.iter().map(|p| p.name.as_str()).collect();
                println!(
                    "| {} | {} | {} | {:.0} | {:.0} × {:.0} × {:.0} |",
                    o.name,
                    o.category,
                    parts.join(", "),
                    o.mass() * 1e3,
                    d.x,
                    d.y,
                    d.z
                );
            }
            Ok(())
        }
        ObjectsCommand::Show { object, dir, out } => {
            let path = if object.ends_with(".toml") {
                PathBuf::from(&object)
            } else {
                dir.join(format!("{object}.toml"))
            };
            let o = ObjectSpec::load(&path)?;
            let out = out.unwrap_or_else(|| PathBuf::from(format!("{}.png", o.name)));
            let legend = partgrasp::scene::preview::write_part_png(&o, &out)?;
            println!("wrote {}", out.display());
            for (name, [r, g, b]) in legend {
                println!("  #{r:02x}{g:02x}{b:02x}  {name}");
            }
            Ok(())
        }
        ObjectsCommand::Generate {
            names,
            seed,
            out,
            check,
        } => {
            let names: Vec<String> = if names.is_empty() {
                library::catalog().map(|(n, ..)| n.to_string()).collect()
            } else {
                names
            };
            let variant = seed.map_or(Variant::Reference, Variant::Seed);
            let mut stale = Vec::new();
            for name in &names {
                let g = library::generate(name, variant).with_context(|| {
                    let known: Vec<&str> = library::catalog().map(|(n, ..)| n).collect();
                    format!("no generator `{name}`; known: {}", known.join(", "))
                })?;
                let text = library::to_toml(name, variant, &g);
                let path = out.join(format!("{name}.toml"));
                if check {
                    if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
                        stale.push(path.display().to_string());
                    }
                    continue;
                }
                // Built before writing: a generator bug fails here, not at the next run.
                ObjectSpec::from_file(&g.file, &path)
                    .with_context(|| format!("generated {name} does not load"))?;
                std::fs::create_dir_all(&out)?;
                std::fs::write(&path, text)
                    .with_context(|| format!("writing {}", path.display()))?;
                println!("wrote {}", path.display());
            }
            if !stale.is_empty() {
                anyhow::bail!(
                    "out of date with the generators (run `partgrasp objects generate`): {}",
                    stale.join(", ")
                );
            }
            Ok(())
        }
    }
}

/// The object TOML files in a folder, sorted.
fn object_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    Ok(paths)
}

/// Puts the scenario on the engine(s) the command line asks for ([`ensure_engines`] then checks them).
fn apply_engine(scenario: &mut Scenario, engine: RunEngineArg) -> Result<()> {
    let wanted = match engine {
        RunEngineArg::Rapier => vec![EngineKind::Rapier],
        RunEngineArg::Mujoco => vec![EngineKind::Mujoco],
        RunEngineArg::Both => vec![EngineKind::Rapier, EngineKind::Mujoco],
    };
    match wanted.as_slice() {
        [one] => scenario.set_engine(*one),
        _ => scenario.run_on_both_engines(),
    }
    Ok(())
}

/// An episode on an engine this build lacks (from the scenario's `engine` or `--engine`) is a run error
/// before any episode runs, not a fault of each.
fn ensure_engines(scenario: &Scenario) -> Result<()> {
    match scenario.specs.iter().find(|s| !s.engine.available()) {
        Some(spec) => anyhow::bail!(
            "{}: engine {}: {}",
            scenario.path.display(),
            spec.engine.name(),
            EngineKind::MUJOCO_MISSING
        ),
        None => Ok(()),
    }
}

/// The command-line options a run was started with (kept in its manifest for resume and replay).
struct RunOptions {
    only: Option<String>,
    sensor: Option<SensorArg>,
    segmenter: Option<SegmenterArg>,
    engine: Option<RunEngineArg>,
    captures: bool,
    record: Option<RecordArg>,
}

/// The scenario of the run in `dir`, loaded from the path its manifest names; an error if the scenario
/// file or any input (layout, objects, robot files) changed since the run started.
fn scenario_from_manifest(dir: &Path) -> Result<(Scenario, RunOptions)> {
    let path = dir.join("manifest.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let m: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a partgrasp manifest", path.display()))?;
    let options = RunOptions {
        only: m["options"]["only"].as_str().map(str::to_string),
        sensor: m["options"]["sensor"]
            .as_str()
            .map(|s| <SensorArg as clap::ValueEnum>::from_str(s, false))
            .transpose()
            .map_err(|e| anyhow::anyhow!("{}: options.sensor: {e}", path.display()))?,
        segmenter: m["options"]["segmenter"]
            .as_str()
            .map(|s| <SegmenterArg as clap::ValueEnum>::from_str(s, false))
            .transpose()
            .map_err(|e| anyhow::anyhow!("{}: options.segmenter: {e}", path.display()))?,
        engine: m["options"]["engine"]
            .as_str()
            .map(|s| <RunEngineArg as clap::ValueEnum>::from_str(s, false))
            .transpose()
            .map_err(|e| anyhow::anyhow!("{}: options.engine: {e}", path.display()))?,
        captures: m["options"]["captures"].as_bool().unwrap_or(false),
        record: m["options"]["record"]
            .as_str()
            .map(|s| <RecordArg as clap::ValueEnum>::from_str(s, false))
            .transpose()
            .map_err(|e| anyhow::anyhow!("{}: options.record: {e}", path.display()))?,
    };
    let given = PathBuf::from(
        m["scenario_path"]
            .as_str()
            .with_context(|| format!("{}: no scenario_path", path.display()))?,
    );
    // As given when the run started (relative to that working directory), else absolute.
    let scenario_path = match m["scenario_path_absolute"].as_str() {
        Some(abs) if !given.exists() => PathBuf::from(abs),
        _ => given,
    };
    let mut scenario = Scenario::load(&scenario_path)
        .with_context(|| format!("loading scenario {}", scenario_path.display()))?;
    // Before the hashes: the segmenter's model files are inputs too.
    if let Some(segmenter) = options.segmenter {
        scenario.set_segmenter(segmenter.into())?;
    }
    let now = format!("{:016x}", scenario.file_hash);
    if m["scenario_hash"].as_str() != Some(now.as_str()) {
        anyhow::bail!(
            "{}: the scenario {} changed since the run started (hash {} then, {now} now); \
             resuming or replaying would mix two experiments",
            path.display(),
            scenario_path.display(),
            m["scenario_hash"]
        );
    }
    if let Some(then) = m["asset_hashes"].as_object() {
        let current = scenario.asset_hashes()?;
        let changed: Vec<String> = then
            .iter()
            .filter(|(file, hash)| current.get(*file).map(String::as_str) != hash.as_str())
            .map(|(file, _)| file.clone())
            .collect();
        if !changed.is_empty() {
            anyhow::bail!(
                "{}: inputs changed since the run started: {}",
                path.display(),
                changed.join(", ")
            );
        }
    }
    Ok((scenario, options))
}

/// Re-runs one finished episode from its run's manifest and checks it reproduces the recorded result.
fn replay(run: &Path, episode: &str, record: bool) -> Result<()> {
    if record && !partgrasp::record::AVAILABLE {
        anyhow::bail!(
            "--record needs Rerun support: build with `cargo run --release --features rerun -- …`"
        );
    }
    let (mut scenario, options) = scenario_from_manifest(run)?;
    if let Some(sensor) = options.sensor {
        scenario.set_sensor(sensor.into());
    }
    if let Some(engine) = options.engine {
        apply_engine(&mut scenario, engine)?;
    }
    ensure_engines(&scenario)?;
    let spec = scenario
        .specs
        .iter()
        .find(|s| s.episode_id == episode)
        .with_context(|| format!("{} has no episode {episode:?}", scenario.path.display()))?;
    let episodes = run.join("episodes.jsonl");
    let recorded = report::read_episodes(&episodes)
        .with_context(|| format!("reading {}", episodes.display()))?
        .into_iter()
        .find(|r| r.episode_id == episode)
        .with_context(|| format!("{episode} did not finish in {}", run.display()))?;
    let target = record.then(|| RecordTarget {
        mode: RecordMode::All,
        dir: run.join("replays"),
    });
    let (again, recording) = scenario.run_one_recorded(spec, target.as_ref())?;
    if let Some(path) = recording {
        println!("recording: {}", path.display());
    }
    let strip = |r: &partgrasp::episode::EpisodeRecord| -> Result<serde_json::Value> {
        let mut v = serde_json::to_value(r)?;
        if let Some(o) = v.as_object_mut() {
            o.retain(|k, _| !k.ends_with("_ms"));
        }
        Ok(v)
    };
    let (then, now) = (strip(&recorded)?, strip(&again)?);
    if then == now {
        println!(
            "{episode}: reproduced ({}, {})",
            if again.success { "success" } else { "failure" },
            again.failure.map_or("-", |f| f.as_str())
        );
        return Ok(());
    }
    let differing: Vec<String> = then
        .as_object()
        .into_iter()
        .flatten()
        .filter(|(k, v)| now.get(k.as_str()) != Some(v))
        .map(|(k, v)| format!("{k}: recorded {v}, replayed {}", now[k.as_str()]))
        .collect();
    anyhow::bail!("{episode} did not reproduce:\n  {}", differing.join("\n  "))
}

/// The run's manifest (None if it has none or it does not parse).
fn read_manifest(run: &Path) -> Option<serde_json::Value> {
    std::fs::read_to_string(run.join("manifest.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
}

/// Episodes already in a run's episodes.jsonl (0 when there is none yet), so a resumed run's clock
/// counts only the episodes this invocation ran.
fn read_episode_count(episodes: &Path) -> usize {
    report::read_episodes(episodes).map_or(0, |r| r.len())
}

/// The report of a run's records, holding what its manifest says about the scenario (the
/// `[thresholds]` it declared and the robots it could not run) and the wall clock the run's own
/// report.json kept.
fn report_of(run: &Path, records: &[partgrasp::episode::EpisodeRecord]) -> report::Report {
    let clock = report::Report::load(&run.join("report.json"))
        .ok()
        .and_then(|r| r.timings.run);
    let manifest = read_manifest(run);
    let field = |key: &str| manifest.as_ref().map(|m| m[key].clone());
    report::Report::new(records)
        .with_thresholds(
            field("thresholds")
                .and_then(|v| serde_json::from_value(v).ok())
                .unwrap_or_default(),
        )
        .with_unavailable(
            field("unavailable_robots")
                .and_then(|v| serde_json::from_value(v).ok())
                .unwrap_or_default(),
        )
        .with_clock(clock)
}

/// A run directory's report (rebuilt from its episodes), or a report.json as written.
fn load_report(path: &Path) -> Result<report::Report> {
    if path.is_dir() {
        let episodes = path.join("episodes.jsonl");
        let records = report::read_episodes(&episodes)
            .with_context(|| format!("reading {}", episodes.display()))?;
        Ok(report_of(path, &records))
    } else {
        report::Report::load(path).with_context(|| format!("reading {}", path.display()))
    }
}

fn report_run(run: &Path) -> Result<()> {
    let episodes = run.join("episodes.jsonl");
    let records = report::read_episodes(&episodes)
        .with_context(|| format!("reading {}", episodes.display()))?;
    let summary = report_of(run, &records);
    summary.write(run, &records)?;
    print!("{}", summary.table());
    println!(
        "reports: {}, {}, {}",
        run.join("report.json").display(),
        run.join("report.md").display(),
        run.join("report.html").display()
    );
    Ok(())
}

fn compare_runs(
    baseline: &Path,
    candidate: &Path,
    thresholds: compare::Thresholds,
    junit: Option<&Path>,
    markdown: Option<&Path>,
    json: bool,
) -> Result<()> {
    let base = load_report(baseline)?;
    let cand = load_report(candidate)?;
    let comparison = compare::compare(&base, &cand, thresholds.or_scenario(&cand.thresholds));
    let summary = comparison.markdown();
    if let Some(path) = junit {
        std::fs::write(
            path,
            comparison.junit(&format!("partgrasp.{}", cand.scenario)),
        )
        .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = markdown {
        std::fs::write(path, &summary).with_context(|| format!("writing {}", path.display()))?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&comparison)?);
    } else {
        print!("{summary}");
    }
    match comparison.regressions() {
        0 => Ok(()),
        n => anyhow::bail!("{n} regression(s) against {}", baseline.display()),
    }
}

fn validate_sensor(seed: u64, json: bool) -> Result<()> {
    let checks = sensor_validate::run_all(Default::default(), Default::default(), seed);
    if json {
        println!("{}", serde_json::to_string_pretty(&checks)?);
    } else {
        print!("{}", sensor_validate::table(&checks));
    }
    let failed = checks.iter().filter(|c| !c.pass).count();
    if failed > 0 {
        anyhow::bail!("{failed} sensor validation checks failed");
    }
    Ok(())
}

/// Writes the MJCF of one episode's scene (the robot at its home configuration, the object where the
/// episode places it).
fn write_mjcf(scenario_path: &Path, episode: Option<String>, out: &Path) -> Result<()> {
    let scenario = Scenario::load(scenario_path)
        .with_context(|| format!("loading scenario {}", scenario_path.display()))?;
    let spec = match &episode {
        Some(filter) => scenario
            .specs
            .iter()
            .find(|s| s.episode_id.contains(filter.as_str())),
        None => scenario.specs.first(),
    }
    .with_context(|| {
        format!(
            "no episode of {} has an id containing {:?}",
            scenario_path.display(),
            episode.clone().unwrap_or_default()
        )
    })?;
    let scene = partgrasp::scene::Scene::place(
        &scenario.layout,
        &scenario.objects[&spec.object],
        spec.placement_seed,
    );
    let robot = &scenario.rigs[&spec.robot].robot;
    let mjcf = partgrasp::physics::mjcf::compile(&scene, robot, &scenario.settings.physics)?;
    std::fs::write(out, &mjcf.xml).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "{}: {} geoms ({} on the object), {} actuators -> {}",
        spec.episode_id,
        mjcf.geoms.len(),
        mjcf.geoms
            .iter()
            .filter(|(_, o)| matches!(o, partgrasp::physics::mjcf::GeomOwner::Object { .. }))
            .count(),
        mjcf.actuators.len(),
        out.display()
    );
    Ok(())
}

fn render(
    scenario_path: &Path,
    episode: Option<String>,
    out: &Path,
    sensor: Option<SensorArg>,
) -> Result<()> {
    let mut scenario = Scenario::load(scenario_path)
        .with_context(|| format!("loading scenario {}", scenario_path.display()))?;
    if let Some(sensor) = sensor {
        scenario.set_sensor(sensor.into());
    }
    match &episode {
        Some(filter) => scenario
            .specs
            .retain(|s| s.episode_id.contains(filter.as_str())),
        None => scenario.specs.truncate(1),
    }
    if scenario.specs.is_empty() {
        anyhow::bail!(
            "no episode of {} has an id containing {:?}",
            scenario_path.display(),
            episode.unwrap_or_default()
        );
    }
    scenario.settings.capture_dir = Some(out.to_path_buf());
    scenario.settings.stop_after_capture = true;
    for spec in &scenario.specs {
        let record = scenario.run_one(spec);
        if let Some(reason) = record.failure {
            anyhow::bail!(
                "{}: {} ({})",
                spec.episode_id,
                reason.as_str(),
                record.failure_detail.unwrap_or_default()
            );
        }
        println!(
            "{}: {} sensor, {} cloud points -> {}",
            spec.episode_id,
            spec.sensor.name(),
            record.cloud_points,
            out.join(&spec.episode_id).display()
        );
    }
    Ok(())
}

/// UTC "YYYYMMDD-HHMMSS" from the system clock (civil-from-days, H. Hinnant's algorithm).
fn timestamp() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

fn write_manifest(
    dir: &Path,
    scenario: &Scenario,
    threads: usize,
    episodes: usize,
    options: serde_json::Value,
) -> Result<()> {
    let manifest = serde_json::json!({
        "options": options,
        "scenario_path_absolute": std::fs::canonicalize(&scenario.path).ok(),
        "scenario": scenario.name,
        "scenario_path": scenario.path,
        "scenario_hash": format!("{:016x}", scenario.file_hash),
        "seed": scenario.seed,
        "thresholds": scenario.thresholds,
        "unavailable_robots": scenario.unavailable_robots,
        "asset_hashes": scenario.asset_hashes()?,
        "partgrasp_version": env!("CARGO_PKG_VERSION"),
        "threads": threads,
        "episodes": episodes,
        "settings": scenario.settings,
    });
    let path = dir.join("manifest.json");
    std::fs::write(&path, serde_json::to_string_pretty(&manifest)?)
        .with_context(|| format!("writing {}", path.display()))
}

fn run(args: RunArgs) -> Result<()> {
    let RunArgs {
        scenario: scenario_path,
        resume,
        runs,
        out,
        threads,
        mut only,
        mut sensor,
        mut segmenter,
        mut captures,
        mut engine,
        mut record,
        quiet,
        json,
    } = args;
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("configuring worker threads")?;
    }
    // A resumed run takes its scenario and options from its manifest.
    let mut scenario = match &resume {
        Some(dir) => {
            let (scenario, options) = scenario_from_manifest(dir)?;
            (only, sensor, segmenter, engine, captures, record) = (
                options.only,
                options.sensor,
                options.segmenter,
                options.engine,
                options.captures,
                options.record,
            );
            scenario
        }
        None => {
            let path = scenario_path.context("name a scenario, or --resume a run directory")?;
            Scenario::load(&path).with_context(|| format!("loading scenario {}", path.display()))?
        }
    };
    if let Some(sensor) = sensor {
        scenario.set_sensor(sensor.into());
    }
    if let Some(segmenter) = segmenter {
        scenario.set_segmenter(segmenter.into())?;
    }
    if let Some(engine) = engine {
        apply_engine(&mut scenario, engine)?;
    }
    if let Some(filter) = &only {
        scenario.retain_matching(filter);
    }
    ensure_engines(&scenario)?;
    let dir = match &resume {
        Some(dir) => dir.clone(),
        None => out.unwrap_or_else(|| runs.join(&scenario.name).join(timestamp())),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    scenario.record = record_target(&dir, record)?;
    if resume.is_none() {
        if dir.join("episodes.jsonl").exists() {
            anyhow::bail!(
                "{} already holds a run (episodes.jsonl); choose a new --out, or --resume it",
                dir.display()
            );
        }
        let options = serde_json::json!({
            "only": only,
            "sensor": sensor.and_then(|s| clap::ValueEnum::to_possible_value(&s).map(|v| v.get_name().to_string())),
            "segmenter": segmenter.and_then(|s| clap::ValueEnum::to_possible_value(&s).map(|v| v.get_name().to_string())),
            "engine": engine.and_then(|e| clap::ValueEnum::to_possible_value(&e).map(|v| v.get_name().to_string())),
            "captures": captures,
            "record": scenario.record.as_ref().map_or(RecordMode::None, |t| t.mode),
        });
        write_manifest(
            &dir,
            &scenario,
            rayon::current_num_threads(),
            scenario.specs.len(),
            options,
        )?;
    }
    for u in &scenario.unavailable_robots {
        eprintln!("warning: robot {} is not run here ({})", u.robot, u.reason);
    }
    if captures {
        scenario.settings.capture_dir = Some(dir.join("captures"));
    }
    let episodes = dir.join("episodes.jsonl");
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(scenario.specs.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes [{elapsed_precise}<{eta_precise}] {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let on_done = |r: &partgrasp::episode::EpisodeRecord| {
        bar.set_message(format!(
            "{} {}",
            r.episode_id,
            if r.success {
                "ok"
            } else {
                r.failure.map_or("?", |f| f.as_str())
            }
        ));
        bar.inc(1);
    };
    let started = std::time::Instant::now();
    // A fresh run's episodes.jsonl does not exist yet (an existing one was refused above).
    let before = if resume.is_some() {
        read_episode_count(&episodes)
    } else {
        0
    };
    let records = if resume.is_some() {
        scenario.resume(&episodes, on_done)?
    } else {
        scenario.run(&episodes, on_done)?
    };
    bar.finish_and_clear();
    let clock = report::timings::RunClock {
        wall_s: started.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        episodes: records.len().saturating_sub(before),
    };
    let summary = report::Report::new(&records)
        .with_thresholds(scenario.thresholds)
        .with_unavailable(scenario.unavailable_robots.clone())
        .with_clock(Some(clock));
    summary.write(&dir, &records)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&summary.objects)?);
    } else if !quiet {
        print!("{}", summary.table());
        println!("{}", summary.headline);
        println!("timing: {}", summary.timings.clock_line());
        println!("episodes: {}", episodes.display());
    }
    Ok(())
}

/// `partgrasp serve-segmenter`: the native model behind the HTTP protocol, one request at a time.
fn serve_segmenter(model: &Path, listen: &str) -> Result<()> {
    let seg = partgrasp::segment::unipart::NativeSegmenter::load(model)?;
    let server = tiny_http::Server::http(listen)
        .map_err(|e| anyhow::anyhow!("cannot listen on {listen}: {e}"))?;
    eprintln!("serving {} on http://{listen}/v1/segment", model.display());
    for mut request in server.incoming_requests() {
        let (method, url) = (
            request.method().as_str().to_string(),
            request.url().to_string(),
        );
        let (status, body) =
            partgrasp::segment::remote::serve_one(&seg, &method, &url, request.as_reader());
        let header = tiny_http::Header::from_bytes("content-type", "application/json")
            .map_err(|_| anyhow::anyhow!("bad header"))?;
        let response = tiny_http::Response::from_string(body)
            .with_status_code(status)
            .with_header(header);
        if let Err(e) = request.respond(response) {
            eprintln!("serve-segmenter: client went away: {e}");
        }
    }
    Ok(())
}

/// `partgrasp segmenter data | train | eval`.
fn segmenter(command: SegmenterCommand) -> Result<()> {
    use partgrasp::segment::{data, eval, train, unipart::NativeSegmenter};
    match command {
        SegmenterCommand::Data {
            config,
            data,
            layout,
        } => {
            let cfg = train::TrainConfig::load(&config)?;
            train::ensure_data(&cfg.data, &Layout::load(&layout)?, &data)?;
            println!("data in {}", data.display());
        }
        SegmenterCommand::Train {
            config,
            data,
            out,
            layout,
            scenarios,
            threads,
        } => {
            if let Some(n) = threads {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build_global()
                    .context("setting the thread count")?;
            }
            let cfg = train::TrainConfig::load(&config)?;
            train::ensure_data(&cfg.data, &Layout::load(&layout)?, &data)?;
            let mut prompts = Vec::new();
            for path in &scenarios {
                let s = Scenario::load_without_models(path)
                    .with_context(|| format!("loading {}", path.display()))?;
                prompts.extend(s.specs.iter().map(|e| e.prompt.clone()));
            }
            let embeddings = partgrasp::segment::text::PromptEmbeddings::minilm();
            let report = train::train(&cfg, &data, &out, &embeddings, &prompts, true)?;
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        SegmenterCommand::Eval {
            model,
            data: data_dir,
            config,
            layout,
            json,
        } => {
            let cfg = train::TrainConfig::load(&config)?;
            train::ensure_data(&cfg.data, &Layout::load(&layout)?, &data_dir)?;
            let seg = NativeSegmenter::load(&model)?;
            let min = cfg.train.min_part_points;
            let mut rows = Vec::new();
            for split in [
                data::Split::HeldOutInstances,
                data::Split::HeldOutCategories,
            ] {
                let samples = data::read_split(&data_dir, split)?;
                for method in [
                    eval::Method::Native(&seg),
                    eval::Method::WholeObject,
                    eval::Method::Oracle,
                ] {
                    rows.extend(eval::evaluate(&method, split, &samples, min)?);
                }
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                print!("{}", eval::markdown(&rows));
            }
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run(*args),
        Command::Objects { command } => objects(command),
        Command::Segmenter { command } => segmenter(command),
        Command::ServeSegmenter { model, listen } => serve_segmenter(&model, &listen),
        Command::ValidateSensor { seed, json } => validate_sensor(seed, json),
        Command::Report { run } => report_run(&run),
        Command::Replay {
            run,
            episode,
            record,
        } => replay(&run, &episode, record),
        Command::Compare {
            baseline,
            candidate,
            alpha,
            max_drop,
            min_success,
            junit,
            markdown,
            json,
        } => compare_runs(
            &baseline,
            &candidate,
            compare::Thresholds {
                alpha,
                max_drop,
                min_success,
            },
            junit.as_deref(),
            markdown.as_deref(),
            json,
        ),
        Command::Mjcf {
            scenario,
            episode,
            out,
        } => write_mjcf(&scenario, episode, &out),
        Command::Render {
            scenario,
            episode,
            out,
            sensor,
        } => render(&scenario, episode, &out, sensor),
        Command::ValidatePhysics {
            engine,
            robot,
            layout,
            objects,
            json,
        } => validate_physics(engine, &robot, &layout, objects, json),
    }
}
