//! The `partgrasp` command line: parse ([`cli`]), call the library, print. Logic lives in the library
//! (`partgrasp::run` for runs, resume and replay; `partgrasp::tools` for everything else).

mod cli;

use std::path::Path;

use anyhow::{Context, Result};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use partgrasp::episode::EpisodeRecord;
use partgrasp::model::robot::Robot;
use partgrasp::model::scene::library::Variant;
use partgrasp::model::scene::{Layout, ObjectSpec};
use partgrasp::output::report::compare;
use partgrasp::run::dir::{load_report, RunDir};
use partgrasp::run::manifest::RunOptions;
use partgrasp::run::{self, RunRequest};
use partgrasp::stage::physics::{EngineKind, PhysicsSettings};
use partgrasp::stage::segment::corrupt::CorruptionSweep;
use partgrasp::tools::{self, validate_physics, validate_sensor};

use cli::{Cli, Command, ObjectsCommand, RunArgs, SegmenterCommand};

fn main() -> Result<()> {
    restore_sigpipe();
    match Cli::parse().command {
        Command::Run(args) => run(*args),
        Command::Objects { command } => objects(command),
        Command::Segmenter { command } => segmenter(command),
        Command::ServeGrasps {
            scenario,
            listen,
            max_body_mb,
            workers,
        } => {
            let defaults = tools::serve::ServeConfig::default();
            let config = tools::serve::ServeConfig {
                limits: partgrasp::stage::segment::remote::ServeLimits {
                    max_body_bytes: max_body_mb.saturating_mul(1 << 20),
                    ..defaults.limits
                },
                workers: workers.unwrap_or(defaults.workers),
                ..defaults
            };
            Ok(tools::serve_grasps::serve(&scenario, &listen, &config)?)
        }
        Command::ServeSegmenter {
            model,
            listen,
            max_body_mb,
            max_points,
            workers,
            max_inflight,
            max_connections,
            read_timeout_s,
            install_encoder,
        } => {
            if !(read_timeout_s.is_finite() && read_timeout_s > 0.0 && read_timeout_s < 1e6) {
                anyhow::bail!("--read-timeout-s: expected a number of seconds in (0, 10^6)");
            }
            let defaults = tools::serve::ServeConfig::default();
            let config = tools::serve::ServeConfig {
                limits: partgrasp::stage::segment::remote::ServeLimits {
                    max_body_bytes: max_body_mb.saturating_mul(1 << 20),
                    max_points,
                },
                workers: workers.unwrap_or(defaults.workers),
                max_inflight,
                max_connections,
                read_timeout: std::time::Duration::from_secs_f64(read_timeout_s),
                install_encoder,
            };
            Ok(tools::serve::serve(&model, &listen, &config)?)
        }
        Command::ValidateSensor { seed, json } => validate_sensor(seed, json),
        Command::Report { run } => report_run(&run),
        Command::Merge { dirs, out, partial } => merge(&dirs, &out, partial),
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
            max_fault_rate,
            across,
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
                max_fault_rate,
            },
            across,
            junit.as_deref(),
            markdown.as_deref(),
            json,
        ),
        Command::Mjcf {
            scenario,
            episode,
            out,
        } => {
            println!(
                "{}",
                tools::inspect::write_mjcf(&scenario, episode.as_deref(), &out)?
            );
            Ok(())
        }
        Command::Render {
            scenario,
            episode,
            out,
            sensor,
        } => {
            for line in tools::inspect::render(&scenario, episode.as_deref(), &out, sensor)? {
                println!("{line}");
            }
            Ok(())
        }
        Command::ValidatePhysics {
            engine,
            robot,
            layout,
            objects,
            json,
        } => validate_physics(engine, &robot, &layout, objects.as_deref(), json),
    }
}

fn set_threads(threads: Option<usize>) -> Result<()> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("configuring worker threads")?;
    }
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    set_threads(args.threads)?;
    let shard = match args.resume {
        Some(_) => None,
        None => run::shard::resolve(args.shard, |k| std::env::var(k).ok())?,
    };
    if let Some((shard, source)) = &shard {
        if !args.quiet || *source != run::shard::ShardSource::Flag {
            eprintln!("shard {shard} ({})", source.describe());
        }
    }
    let request = match args.resume {
        Some(dir) => RunRequest::Resume { dir },
        None => RunRequest::Fresh {
            scenario: args
                .scenario
                .context("name a scenario, or --resume a run directory")?,
            out: args.out,
            runs: args.runs,
            options: RunOptions {
                only: args.only,
                sensor: args.sensor,
                segmenter: args.segmenter,
                grasp: args.grasp,
                corrupt: (!args.corrupt.is_empty())
                    .then(|| Box::new(CorruptionSweep::from_flags(&args.corrupt))),
                engine: args.engine,
                captures: args.captures,
                record: Default::default(),
                thumbnails: args.thumbnails,
                shard: shard.map(|(s, _)| s),
            },
            record: args.record,
            resume_existing: args.resume_if_exists,
        },
    };
    let prepared = run::prepare(request, rayon::current_num_threads())?;
    for u in &prepared.scenario.unavailable_robots {
        eprintln!("warning: robot {} is not run here ({})", u.robot, u.reason);
    }
    let bar = progress_bar(args.quiet, prepared.scenario.specs.len());
    let run_dir = prepared.dir.path.clone();
    let finished = prepared.execute(|r: &EpisodeRecord| {
        let verdict = match (r.success, r.failure) {
            (true, _) => "ok",
            (false, Some(f)) => f.as_str(),
            (false, None) => "?",
        };
        bar.set_message(format!("{} {verdict}", r.episode_id));
        bar.inc(1);
    });
    // A run error (a full disk, an unwritable capture) stopped the run: say what is kept and how to go on.
    let finished = finished.map_err(|e| {
        anyhow::Error::new(e).context(format!(
            "the run stopped; every finished episode is kept in {0}/episodes.jsonl \
             (continue with `partgrasp run --resume {0}`)",
            run_dir.display()
        ))
    })?;
    bar.finish_and_clear();
    let summary = &finished.report;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary.objects)?);
    } else if !args.quiet {
        print!("{}", summary.table());
        println!("{}", summary.headline);
        println!("timing: {}", summary.timings.clock_line());
        println!("episodes: {}", finished.dir.episodes().display());
    }
    Ok(())
}

/// A closed pipe ends the process, as it does for `cat` or `grep`: Rust starts with SIGPIPE ignored, so
/// `partgrasp report DIR | head` panicked in `println!` with "Broken pipe".
fn restore_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any thread exists; SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn progress_bar(quiet: bool, episodes: usize) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(episodes as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} episodes [{elapsed_precise}<{eta_precise}] {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

fn replay(run: &Path, episode: &str, record: bool) -> Result<()> {
    let replayed = run::replay::replay(run, episode, record)?;
    if let Some(path) = &replayed.recording {
        println!("recording: {}", path.display());
    }
    if !replayed.differences.is_empty() {
        anyhow::bail!(
            "{episode} did not reproduce:\n  {}",
            replayed.differences.join("\n  ")
        );
    }
    let r = &replayed.record;
    println!(
        "{episode}: reproduced ({}, {})",
        if r.success { "success" } else { "failure" },
        r.failure.map_or("-", |f| f.as_str())
    );
    Ok(())
}

fn merge(dirs: &[std::path::PathBuf], out: &Path, partial: bool) -> Result<()> {
    let merged = run::merge::merge(dirs, out, partial)?;
    print!("{}", merged.report.table());
    println!("{}", merged.report.headline);
    println!("timing: {}", merged.report.timings.clock_line());
    println!("episodes: {}", merged.dir.episodes().display());
    if !merged.missing.is_empty() {
        eprintln!(
            "warning: partial merge, {} episodes missing (listed in the report)",
            merged.missing.len()
        );
    }
    Ok(())
}

fn report_run(run: &Path) -> Result<()> {
    let dir = RunDir::open(run);
    let records = dir.records()?;
    let summary = dir.report(&records);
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
    across: Option<partgrasp::output::report::conditions::Dimension>,
    junit: Option<&Path>,
    markdown: Option<&Path>,
    json: bool,
) -> Result<()> {
    let base = load_report(baseline)?;
    let cand = load_report(candidate)?;
    let thresholds = thresholds.or_scenario(&cand.thresholds);
    let comparison = compare::compare_across(&base, &cand, thresholds, across);
    let summary = comparison.markdown();
    if let Some(path) = junit {
        let xml = comparison.junit(&format!("partgrasp.{}", cand.scenario));
        std::fs::write(path, xml).with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = markdown {
        std::fs::write(path, &summary).with_context(|| format!("writing {}", path.display()))?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&comparison)?);
    } else {
        print!("{summary}");
    }
    if !comparison.is_valid() {
        anyhow::bail!(
            "comparison not valid, no regression judged: {}",
            comparison.invalid.join("; ")
        );
    }
    match comparison.regressions() {
        0 => Ok(()),
        n => anyhow::bail!("{n} regression(s) against {}", baseline.display()),
    }
}

fn validate_sensor(seed: u64, json: bool) -> Result<()> {
    let checks = validate_sensor::run_all(Default::default(), Default::default(), seed);
    if json {
        println!("{}", serde_json::to_string_pretty(&checks)?);
    } else {
        print!("{}", validate_sensor::table(&checks));
    }
    match checks.iter().filter(|c| !c.pass).count() {
        0 => Ok(()),
        failed => anyhow::bail!("{failed} sensor validation checks failed"),
    }
}

fn validate_physics(
    engine: EngineKind,
    robot: &Path,
    layout: &Path,
    objects: Option<&Path>,
    json: bool,
) -> Result<()> {
    let robot = Robot::load(robot).with_context(|| format!("loading robot {}", robot.display()))?;
    let layout =
        Layout::load(layout).with_context(|| format!("loading layout {}", layout.display()))?;
    let objects = tools::objects::load_all(objects.unwrap_or(Path::new("scenes/objects")))?;
    let bench = validate_physics::Bench {
        engine,
        settings: PhysicsSettings::default(),
        robot: &robot,
        layout: &layout,
    };
    let checks = bench.all(&objects)?;
    // Shown, not counted: the default table is softer than this scene allows (a known limitation,
    // `PhysicsSettings::fixed_contact_natural_frequency`).
    let known_limitations = [bench.table_stiffness()?];
    if json {
        let both = serde_json::json!({ "checks": checks, "known_limitations": known_limitations });
        println!("{}", serde_json::to_string_pretty(&both)?);
    } else {
        print!("{}", validate_physics::table(&checks));
        println!("known limitation, not counted:");
        print!("{}", validate_physics::table(&known_limitations));
    }
    match checks.iter().filter(|c| !c.pass).count() {
        0 => Ok(()),
        failed => anyhow::bail!("{failed} physics validation checks failed"),
    }
}

fn objects(command: ObjectsCommand) -> Result<()> {
    match command {
        ObjectsCommand::List { dir } => print!("{}", tools::objects::table(&dir)?),
        ObjectsCommand::Check {
            object,
            dir,
            out,
            json,
        } => {
            let path = object_path(&object, &dir);
            let stem = path
                .file_stem()
                .map_or("object".into(), |s| s.to_string_lossy());
            let out = out.unwrap_or_else(|| format!("{stem}-check.png").into());
            let c = tools::objects_check::check(&path, Some(&out))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&c)?);
            } else {
                print!("{}", tools::objects_check::table(&c));
                println!("wrote {}", out.display());
            }
            let refused: usize = c.parts.iter().map(|p| p.refused).sum();
            if !c.holes_kept() || refused > 0 {
                anyhow::bail!(
                    "{}: {refused} refused pieces, through-holes {} of {} kept",
                    path.display(),
                    c.holes_pieces.min(c.holes_source),
                    c.holes_source
                );
            }
        }
        ObjectsCommand::Triangulate {
            objects,
            dir,
            edge_mm,
            out,
        } => {
            let paths = if objects.is_empty() {
                tools::objects::object_files(&dir)?
            } else {
                objects.iter().map(|o| object_path(o, &dir)).collect()
            };
            for path in &paths {
                let (obj, toml) = tools::triangulate::triangulate(path, edge_mm * 1e-3, &out)?;
                println!("wrote {} and {}", obj.display(), toml.display());
            }
        }
        ObjectsCommand::Import(args) => {
            let request = tools::import::ImportRequest::from(args);
            let mut ask = ask_at_terminal;
            let interactive = std::io::IsTerminal::is_terminal(&std::io::stdin());
            let asker: Option<tools::import::Asker> =
                if interactive { Some(&mut ask) } else { None };
            let done = tools::import::import(&request, asker)?;
            print!("{}", done.report);
            println!("wrote {} and {}", done.toml.display(), done.png.display());
        }
        ObjectsCommand::Show { object, dir, out } => {
            let path = object_path(&object, &dir);
            let o = ObjectSpec::load(&path)?;
            let out = out.unwrap_or_else(|| format!("{}.png", o.name).into());
            let legend = tools::preview::write_part_png(&o, &out)?;
            println!("wrote {}", out.display());
            for (name, [r, g, b]) in legend {
                println!("  #{r:02x}{g:02x}{b:02x}  {name}");
            }
        }
        ObjectsCommand::Generate {
            names,
            seed,
            out,
            check,
        } => {
            let variant = seed.map_or(Variant::Reference, Variant::Seed);
            let done = tools::objects::generate(&names, variant, &out, check)?;
            for path in &done.written {
                println!("wrote {}", path.display());
            }
            if !done.stale.is_empty() {
                let stale: Vec<String> =
                    done.stale.iter().map(|p| p.display().to_string()).collect();
                anyhow::bail!(
                    "out of date with the generators (run `partgrasp objects generate`): {}",
                    stale.join(", ")
                );
            }
        }
    }
    Ok(())
}

/// An object name (a file stem in `dir`), or a path to an object TOML.
/// Asks on the terminal which reading of an ambiguous input is meant (None: no answer).
fn ask_at_terminal(q: &tools::import::Question) -> Option<usize> {
    use std::io::Write as _;
    eprintln!("the {} is ambiguous ({} settles it):", q.what, q.flag);
    for (k, c) in q.choices.iter().enumerate() {
        eprintln!("  {}) {c}", k + 1);
    }
    eprint!("which? [1-{}] ", q.choices.len());
    std::io::stderr().flush().ok()?;
    let mut line = String::new();
    std::io::stdin().read_line(&mut line).ok()?;
    line.trim().parse::<usize>().ok()?.checked_sub(1)
}

fn object_path(object: &str, dir: &Path) -> std::path::PathBuf {
    if object.ends_with(".toml") {
        object.into()
    } else {
        dir.join(format!("{object}.toml"))
    }
}

/// `partgrasp segmenter data | train | eval`.
fn segmenter(command: SegmenterCommand) -> Result<()> {
    use partgrasp::run::scenario::Scenario;
    use partgrasp::stage::segment::{text::PromptEmbeddings, unipart::NativeSegmenter};
    use partgrasp::tools::unipart::{data, eval, train};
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
            set_threads(threads)?;
            let cfg = train::TrainConfig::load(&config)?;
            train::ensure_data(&cfg.data, &Layout::load(&layout)?, &data)?;
            let mut prompts = Vec::new();
            for path in &scenarios {
                let s = Scenario::load_without_models(path)?;
                prompts.extend(s.specs.iter().map(|e| e.prompt.clone()));
            }
            let embeddings = PromptEmbeddings::minilm();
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
