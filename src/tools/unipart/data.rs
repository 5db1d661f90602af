//! The data engine: LangPart-style text–part training data from the object library's generators, with
//! ground truth where UniPart's pipeline used GPT and SAM.
//!
//! For each category and instance seed it builds the object, places it on the table as an episode
//! would, and renders it with the D415 model the robot carries (the analytic error model at the
//! robot's 848×480 mode, back-projected and cropped exactly as the episode's cloud):
//! - **single-view** clouds from wrist-camera poses around the robot's observation pose;
//! - **whole-object** clouds fused from eight views around the object (the table hides the bottom).
//!
//! Each point keeps its true part. Prompts are made at training time from the part's name and
//! synonyms in both of the paper's forms. Splits: **train** and **held-out instances** draw disjoint
//! seed ranges of the training categories; **held-out categories** are never trained on; the 20
//! reference objects (`Variant::Reference`) are never drawn at all. Everything follows from one seed.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{Point3, Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::base::error::{Error, Result};
use crate::base::math::Iso;
use crate::model::scene::library::{self, Variant};
use crate::model::scene::{Layout, ObjectSpec, Scene};
use crate::stage::segment::tensor_file::{Dtype, RawTensor, TensorFile};
use crate::stage::segment::unipart::geometry::P3;
use crate::stage::sensor::{
    back_project, CameraSpec, CloudSettings, DepthSensor, SceneGeometry, SensorKind, SensorSettings,
};

/// `partgrasp segmenter data` settings (the `[data]` table of a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DataConfig {
    pub seed: u64,
    /// Instances per training category in the training split.
    pub train_instances: usize,
    /// Instances per category in each held-out split.
    pub eval_instances: usize,
    /// Single-view clouds per instance.
    pub views: usize,
    /// Categories never trained on (zero-shot evaluation).
    pub held_out_categories: Vec<String>,
    /// Samples per shard file.
    pub shard_size: usize,
    /// Clouds with fewer object points are skipped.
    pub min_points: usize,
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            seed: 7,
            train_instances: 40,
            eval_instances: 6,
            views: 3,
            // Each shares part names with a trained category (teapot, kitchen knife, hammer, basket),
            // as the paper's unseen Objaverse categories share part vocabulary with PartNet's.
            held_out_categories: ["kettle", "spatula", "toothbrush", "bucket"]
                .map(String::from)
                .to_vec(),
            shard_size: 256,
            min_points: 64,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    HeldOutInstances,
    HeldOutCategories,
}

impl Split {
    pub const ALL: [Split; 3] = [
        Split::Train,
        Split::HeldOutInstances,
        Split::HeldOutCategories,
    ];
    pub fn name(&self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::HeldOutInstances => "held_out_instances",
            Split::HeldOutCategories => "held_out_categories",
        }
    }
    /// Instance seeds: disjoint ranges per split.
    fn seed_base(&self) -> u64 {
        match self {
            Split::Train => 1_000_000,
            Split::HeldOutInstances => 2_000_000,
            Split::HeldOutCategories => 3_000_000,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "snake_case")]
pub enum CloudKind {
    SingleView,
    WholeObject,
}

/// A part's words, for prompts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartWords {
    pub name: String,
    pub synonyms: Vec<String>,
}

/// One labelled cloud's description (the points live in the shard's tensors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleInfo {
    pub category: String,
    pub instance_seed: u64,
    pub kind: CloudKind,
    pub object_synonyms: Vec<String>,
    pub parts: Vec<PartWords>,
}

/// One labelled cloud: world-frame points and the part index of each (`NO_PART` for none).
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub info: SampleInfo,
    pub points: Vec<P3>,
    pub labels: Vec<u8>,
}

pub const NO_PART: u8 = u8::MAX;

impl Sample {
    /// Parts with at least `min` points in this cloud.
    pub fn visible_parts(&self, min: usize) -> Vec<usize> {
        (0..self.info.parts.len())
            .filter(|&p| self.labels.iter().filter(|&&l| l as usize == p).count() >= min)
            .collect()
    }
}

/// The categories of a split, in catalog order.
pub fn categories(config: &DataConfig, split: Split) -> Vec<String> {
    library::catalog()
        .map(|(n, ..)| n.to_string())
        .filter(|n| match split {
            Split::HeldOutCategories => config.held_out_categories.contains(n),
            _ => !config.held_out_categories.contains(n),
        })
        .collect()
}

/// A camera pose with z forward, y down (the optical frame) looking from `eye` at `target`.
pub fn look_at(eye: Point3<f64>, target: Point3<f64>) -> Iso {
    let z = (target - eye).normalize();
    let up = Vector3::z();
    let y = -(up - z * up.dot(&z)).normalize();
    let x = y.cross(&z);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Iso::from_parts(
        eye.coords.into(),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Renders one instance: `views` wrist-camera clouds and one fused whole-object cloud.
struct Renderer {
    layout: Layout,
    sensor: Box<dyn DepthSensor>,
    cloud: CloudSettings,
}

impl Renderer {
    fn new(layout: Layout) -> Self {
        // The robot's camera mode (robots/franka_panda/robot.toml: 848×480).
        let camera = CameraSpec::d415("data", 848, 480);
        Renderer {
            layout,
            sensor: SensorKind::Analytic.build(&camera, &SensorSettings::default()),
            cloud: CloudSettings::default(),
        }
    }

    fn capture(
        &self,
        geometry: &SceneGeometry,
        world_from_camera: &Iso,
        seed: u64,
    ) -> (Vec<Point3<f64>>, Vec<u8>) {
        let (frame, labels) = self.sensor.capture(geometry, world_from_camera, seed);
        let (cloud, truth) = back_project(
            &frame,
            &labels,
            world_from_camera,
            self.layout.table.top_height,
            self.layout.workspace.center_xy,
            &self.cloud,
        );
        let labels = truth
            .part_of_point
            .iter()
            .map(|p| p.map_or(NO_PART, |p| p.min(254) as u8))
            .collect();
        (cloud.points, labels)
    }

    fn render(&self, category: &str, seed: u64, views: usize) -> Result<Vec<Sample>> {
        let generated = library::generate(category, Variant::Seed(seed)).ok_or_else(|| {
            Error::invalid(
                "data engine",
                "category",
                format!("unknown category `{category}`"),
            )
        })?;
        let object = ObjectSpec::from_file(
            &generated.file,
            Path::new(&format!("generated/{category}-{seed}.toml")),
        )?;
        let scene = Scene::place(&self.layout, &object, seed);
        // One geometry for every view of the instance.
        let geometry = SceneGeometry::without_robot(&scene, &scene.world_from_object);
        let (lo, hi) = object.aabb(&scene.world_from_object.rotation);
        let target = Point3::from(
            scene.world_from_object.translation.vector + (lo.coords + hi.coords) * 0.5,
        );
        let info = |kind| SampleInfo {
            category: category.to_string(),
            instance_seed: seed,
            kind,
            object_synonyms: object.synonyms.clone(),
            parts: object
                .parts
                .iter()
                .map(|p| PartWords {
                    name: p.name.clone(),
                    synonyms: p.synonyms.clone(),
                })
                .collect(),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_da7a);
        let mut out = Vec::new();
        // Wrist views around the observation pose (0.55 m, 0.35 rad from vertical; robot.toml).
        for v in 0..views {
            let distance = rng.random_range(0.40..0.65);
            let tilt: f64 = rng.random_range(0.10..0.75);
            let azimuth: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let aim = target
                + Vector3::new(
                    rng.random_range(-0.03..0.03),
                    rng.random_range(-0.03..0.03),
                    0.0,
                );
            let eye = aim
                + Vector3::new(
                    tilt.sin() * azimuth.cos(),
                    tilt.sin() * azimuth.sin(),
                    tilt.cos(),
                ) * distance;
            let (points, labels) =
                self.capture(&geometry, &look_at(eye, aim), seed * 31 + v as u64);
            out.push(Sample {
                info: info(CloudKind::SingleView),
                points: points.iter().map(p3).collect(),
                labels,
            });
        }
        // Whole object: eight views at two heights, fused on the episode's 3 mm voxel grid.
        let mut seen = HashSet::new();
        let (mut points, mut labels) = (Vec::new(), Vec::new());
        let voxel = self.cloud.voxel.max(1e-4);
        for v in 0..8 {
            let azimuth = v as f64 * std::f64::consts::FRAC_PI_4 + rng.random_range(0.0..0.3);
            let tilt: f64 = if v % 2 == 0 { 0.45 } else { 1.05 };
            let eye = target
                + Vector3::new(
                    tilt.sin() * azimuth.cos(),
                    tilt.sin() * azimuth.sin(),
                    tilt.cos(),
                ) * 0.5;
            let (pts, lbl) = self.capture(&geometry, &look_at(eye, target), seed * 31 + 100 + v);
            for (p, l) in pts.iter().zip(lbl) {
                let key = (
                    (p.x / voxel).floor() as i64,
                    (p.y / voxel).floor() as i64,
                    (p.z / voxel).floor() as i64,
                );
                if seen.insert(key) {
                    points.push(p3(p));
                    labels.push(l);
                }
            }
        }
        out.push(Sample {
            info: info(CloudKind::WholeObject),
            points,
            labels,
        });
        Ok(out)
    }
}

fn p3(p: &Point3<f64>) -> P3 {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// Renders every sample of `split` (in a fixed order, in parallel).
pub fn generate_split(config: &DataConfig, layout: &Layout, split: Split) -> Result<Vec<Sample>> {
    let renderer = Renderer::new(layout.clone());
    let instances = match split {
        Split::Train => config.train_instances,
        _ => config.eval_instances,
    };
    let jobs: Vec<(String, u64)> = categories(config, split)
        .into_iter()
        .flat_map(|c| {
            (0..instances as u64)
                .map(move |i| (c.clone(), split.seed_base() + config.seed * 10_000 + i))
        })
        .collect();
    let views = config.views;
    let rendered: Vec<Result<Vec<Sample>>> = jobs
        .par_iter()
        .map(|(c, s)| renderer.render(c, *s, views))
        .collect();
    let mut out = Vec::new();
    for r in rendered {
        out.extend(
            r?.into_iter()
                .filter(|s| s.points.len() >= config.min_points),
        );
    }
    Ok(out)
}

/// Writes samples as shards `{dir}/{split}-{k:04}.safetensors`: tensors `points` `[T, 3]` f32,
/// `labels` `[T]` u8, `offsets` `[n + 1]` i64; metadata `samples` (JSON list of [`SampleInfo`]).
pub fn write_shards(
    dir: &Path,
    split: Split,
    samples: &[Sample],
    shard_size: usize,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut paths = Vec::new();
    for (k, chunk) in samples.chunks(shard_size.max(1)).enumerate() {
        let path = dir.join(format!("{}-{k:04}.safetensors", split.name()));
        let points: Vec<f32> = chunk
            .iter()
            .flat_map(|s| s.points.iter().flatten().copied())
            .collect();
        let labels: Vec<u8> = chunk
            .iter()
            .flat_map(|s| s.labels.iter().copied())
            .collect();
        let mut offsets = vec![0i64];
        for s in chunk {
            offsets.push(offsets[offsets.len() - 1] + s.points.len() as i64);
        }
        let infos: Vec<&SampleInfo> = chunk.iter().map(|s| &s.info).collect();
        let total = labels.len();
        TensorFile {
            tensors: HashMap::from([
                (
                    "points".to_string(),
                    RawTensor::f32(&points, vec![total, 3]),
                ),
                ("labels".to_string(), RawTensor::u8(labels)),
                ("offsets".to_string(), RawTensor::i64(&offsets)),
            ]),
            metadata: HashMap::from([(
                "samples".to_string(),
                serde_json::to_string(&infos).unwrap_or_default(),
            )]),
        }
        .write(&path)?;
        paths.push(path);
    }
    Ok(paths)
}

/// Reads every shard of `split` in `dir`, in file order.
pub fn read_split(dir: &Path, split: Split) -> Result<Vec<Sample>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| Error::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with(&format!("{}-", split.name())) && n.ends_with(".safetensors")
            })
        })
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        out.extend(read_shard(&f)?);
    }
    Ok(out)
}

pub fn read_shard(path: &Path) -> Result<Vec<Sample>> {
    let file = TensorFile::read(path)?;
    let bad = |m: String| Error::Model {
        path: path.to_path_buf(),
        message: m,
    };
    let infos: Vec<SampleInfo> = serde_json::from_str(file.meta(path, "samples")?)
        .map_err(|e| bad(format!("metadata `samples`: {e}")))?;
    let points = file.tensor(path, "points", Dtype::F32)?.to_f32();
    let labels = file.tensor(path, "labels", Dtype::U8)?.bytes.clone();
    let offsets: Vec<usize> = file
        .tensor(path, "offsets", Dtype::I64)?
        .to_i64()
        .into_iter()
        .map(|v| v.max(0) as usize)
        .collect();
    if offsets.len() != infos.len() + 1
        || offsets.last().copied() != Some(labels.len())
        || points.len() != labels.len() * 3
        || offsets.windows(2).any(|w| w[0] > w[1])
    {
        return Err(bad(format!(
            "inconsistent shard: {} samples, {} offsets, {} labels, {} coordinates",
            infos.len(),
            offsets.len(),
            labels.len(),
            points.len()
        )));
    }
    Ok(infos
        .into_iter()
        .enumerate()
        .map(|(i, info)| {
            let (a, b) = (offsets[i], offsets[i + 1]);
            Sample {
                info,
                points: points[a * 3..b * 3]
                    .chunks_exact(3)
                    .map(|c| [c[0], c[1], c[2]])
                    .collect(),
                labels: labels[a..b].to_vec(),
            }
        })
        .collect())
}

/// The two prompt forms for a part of an object, as the evaluation asks them: the part's name, and
/// "{part} of a {object}" with the category's name.
pub fn eval_prompts(info: &SampleInfo, part: usize) -> [String; 2] {
    use crate::stage::segment::PromptForm;
    let name = &info.parts[part].name;
    let object = info.category.replace('_', " ");
    [
        PromptForm::Part.render(name, &object),
        PromptForm::PartOfObject.render(name, &object),
    ]
}

/// Every prompt training may draw for a part: name and synonyms, alone and "of a" the category or an
/// object synonym.
pub fn training_prompts(info: &SampleInfo, part: usize) -> Vec<String> {
    use crate::stage::segment::PromptForm;
    let words = &info.parts[part];
    let mut objects = vec![info.category.replace('_', " ")];
    objects.extend(info.object_synonyms.iter().cloned());
    let mut out = Vec::new();
    for p in std::iter::once(&words.name).chain(&words.synonyms) {
        out.push(PromptForm::Part.render(p, ""));
        for o in &objects {
            out.push(PromptForm::PartOfObject.render(p, o));
        }
    }
    out
}
