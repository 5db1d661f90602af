//! The `.rrd` writer. Entity paths:
//!
//! - `world/table`, `world/object/<part>` (meshes colored by part, under the object's moving transform),
//!   `world/robot/<link>` (collision shapes under each link's moving transform);
//! - `world/camera` (believed pose + pinhole), `world/camera/depth` (the depth image),
//!   `world/cloud` (colored true positive / false positive / false negative / other);
//! - `world/grasp/candidates/<rank>` and `world/grasp/chosen` (gripper boxes at each TCP pose);
//! - `world/contacts` (points and normals during the hold, green on the target part, red off it);
//! - `episode/prompt`, `episode/verdict` (text logs), `episode/phase`.
//!
//! The timeline is `sim_time` (seconds of simulated time).

use std::path::Path;

use parry3d::shape::SharedShape;

use super::{CaptureTrace, EpisodeTrace, RecordingContext};
use crate::base::error::{Error, Result};
use crate::base::math::Iso;
use crate::episode::EpisodeRecord;
use crate::output::palette::PART_COLORS;

const TIMELINE: &str = "sim_time";

fn rr_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn transform(iso: &Iso) -> rerun::Transform3D {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    rerun::Transform3D::from_translation_rotation(
        [t.x as f32, t.y as f32, t.z as f32],
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}

/// Vertex positions and triangle indices.
type TriangleMesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// A shape as a triangle mesh in the frame `pose` is given in.
fn mesh_of(pose: &Iso, shape: &SharedShape) -> Option<TriangleMesh> {
    let m = crate::model::scene::decompose::TriMesh::of_shape(pose, shape, 24)?;
    let positions = m.vertices.iter().map(|v| v.map(|c| c as f32)).collect();
    Some((positions, m.triangles))
}

/// One mesh of several posed shapes, colored `rgb`.
fn mesh_archetype(shapes: &[(Iso, SharedShape)], rgb: [u8; 3]) -> Option<rerun::Mesh3D> {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for (pose, shape) in shapes {
        if let Some((p, t)) = mesh_of(pose, shape) {
            let base = positions.len() as u32;
            positions.extend(p);
            triangles.extend(
                t.into_iter()
                    .map(|[a, b, c]| [a + base, b + base, c + base]),
            );
        }
    }
    (!positions.is_empty()).then(|| {
        rerun::Mesh3D::new(positions)
            .with_triangle_indices(triangles)
            .with_albedo_factor(rerun::datatypes::Rgba32::from_rgb(rgb[0], rgb[1], rgb[2]))
    })
}

/// The end effector as boxes in the TCP frame: a parallel jaw's palm and fingers at the candidate's
/// width, or the bounding boxes of a hand's shapes at the candidate's contact configuration.
fn candidate_boxes(
    hand: &crate::episode::HandGeometry,
    g: &crate::output::recording::GraspTrace,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    match (hand, &g.hand) {
        (crate::episode::HandGeometry::Dexterous(model), Some(q)) => {
            let (mut centers, mut halves) = (Vec::new(), Vec::new());
            for s in model.shapes(q) {
                let aabb = s
                    .shape
                    .compute_aabb(&crate::base::math::to_pose(&s.tcp_from_shape));
                let c = aabb.center();
                let h = aabb.half_extents();
                centers.push([c.x, c.y, c.z]);
                halves.push([h.x, h.y, h.z]);
            }
            (centers, halves)
        }
        (crate::episode::HandGeometry::ParallelJaw(gripper), _) => gripper_boxes(gripper, g.width),
        _ => (Vec::new(), Vec::new()),
    }
}

/// Gripper boxes (palm and fingers at `width`) in the TCP frame.
fn gripper_boxes(
    g: &crate::stage::grasp::GripperModel,
    width: f64,
) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let mut centers = Vec::new();
    let mut halves = Vec::new();
    let mut push = |min: nalgebra::Vector3<f64>, max: nalgebra::Vector3<f64>| {
        let c = (min + max) / 2.0;
        let h = (max - min) / 2.0;
        centers.push([c.x as f32, c.y as f32, c.z as f32]);
        halves.push([h.x as f32, h.y as f32, h.z as f32]);
    };
    for b in &g.palm {
        push(b.min, b.max);
    }
    for f in &g.fingers {
        let shift = f.opening_direction * (width / 2.0);
        for b in &f.boxes {
            let b = b.shifted(shift);
            push(b.min, b.max);
        }
    }
    (centers, halves)
}

pub fn write(
    path: &Path,
    record: &EpisodeRecord,
    trace: &EpisodeTrace,
    context: &RecordingContext,
) -> Result<()> {
    let err = |e: &dyn std::fmt::Display| rr_err(path, e);
    let rec = rerun::RecordingStreamBuilder::new("partgrasp")
        .recording_id(record.episode_id.clone())
        .save(path)
        .map_err(|e| err(&e))?;
    log_static(&rec, path, record, context)?;
    log_motion(&rec, path, trace, context)?;
    if let Some(c) = &trace.capture {
        log_capture(&rec, path, c)?;
    }
    log_grasps(&rec, path, trace, context)?;
    log_contacts(&rec, path, trace, context)?;
    log_verdict(&rec, path, record, trace)?;
    rec.flush_blocking().map_err(|e| err(&e))?;
    Ok(())
}

/// Static: world frame, table, part meshes (object frame), link meshes (link frames), the prompt.
fn log_static(
    rec: &rerun::RecordingStream,
    path: &Path,
    record: &EpisodeRecord,
    context: &RecordingContext,
) -> Result<()> {
    let log_err = |e: rerun::RecordingStreamError| rr_err(path, e);
    let scene = context.scene;
    let object = &scene.object;
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(log_err)?;
    let (table_pose, table_shape) = scene.layout.table_shape();
    if let Some(m) = mesh_archetype(&[(table_pose, table_shape)], [200, 200, 200]) {
        rec.log_static("world/table", &m).map_err(log_err)?;
    }
    for (i, part) in object.parts.iter().enumerate() {
        if let Some(m) = mesh_archetype(&part.surface, PART_COLORS[i % PART_COLORS.len()]) {
            rec.log_static(format!("world/object/{}", part.name), &m)
                .map_err(log_err)?;
        }
    }
    let links = &context.robot.model.links;
    for link in links {
        let shapes: Vec<(Iso, SharedShape)> = link
            .collisions
            .iter()
            .map(|c| {
                let (shape, pose) = c.posed(&Iso::identity());
                (pose, shape)
            })
            .collect();
        if let Some(m) = mesh_archetype(&shapes, [235, 235, 240]) {
            rec.log_static(format!("world/robot/{}", link.name), &m)
                .map_err(log_err)?;
        }
    }
    rec.log_static(
        "episode/prompt",
        &rerun::TextLog::new(format!(
            "prompt {:?} ({} of {}, {}), robot {}",
            record.prompt,
            record.part,
            record.object,
            record.prompt_form.label(),
            record.robot
        ))
        .with_level(rerun::TextLogLevel::INFO),
    )
    .map_err(log_err)?;

    Ok(())
}

/// Moving: the object and every link, 50 Hz, and the phase as it changes.
fn log_motion(
    rec: &rerun::RecordingStream,
    path: &Path,
    trace: &EpisodeTrace,
    context: &RecordingContext,
) -> Result<()> {
    let log_err = |e: rerun::RecordingStreamError| rr_err(path, e);
    let links = &context.robot.model.links;
    let mut last_phase = None;
    for f in &trace.frames {
        rec.set_duration_secs(TIMELINE, f.time);
        rec.log("world/object", &transform(&f.world_from_object))
            .map_err(log_err)?;
        for (link, pose) in links.iter().zip(&f.world_from_links) {
            rec.log(format!("world/robot/{}", link.name), &transform(pose))
                .map_err(log_err)?;
        }
        if Some(f.phase) != last_phase {
            rec.log("episode/phase", &rerun::TextLog::new(f.phase.as_str()))
                .map_err(log_err)?;
            last_phase = Some(f.phase);
        }
    }

    Ok(())
}

/// The capture: camera, depth, the cloud colored by prediction vs truth.
fn log_capture(rec: &rerun::RecordingStream, path: &Path, c: &CaptureTrace) -> Result<()> {
    let log_err = |e: rerun::RecordingStreamError| rr_err(path, e);
    rec.set_duration_secs(TIMELINE, c.time);
    rec.log("world/camera", &transform(&c.world_from_camera))
        .map_err(log_err)?;
    let k = &c.intrinsics;
    rec.log(
        "world/camera",
        &rerun::Pinhole::new([
            [k.fx as f32, 0.0, 0.0],
            [0.0, k.fy as f32, 0.0],
            [k.cx as f32, k.cy as f32, 1.0],
        ])
        .with_resolution([k.width as f32, k.height as f32]),
    )
    .map_err(log_err)?;
    let bytes: Vec<u8> = c.depth.iter().flat_map(|z| z.to_le_bytes()).collect();
    rec.log(
        "world/camera/depth",
        &rerun::DepthImage::from_data_type_and_bytes(
            bytes,
            [k.width as u32, k.height as u32],
            rerun::datatypes::ChannelDatatype::F32,
        )
        .with_meter(1.0),
    )
    .map_err(log_err)?;
    let colors: Vec<rerun::Color> = (0..c.cloud.len())
        .map(|i| {
            let predicted = c.mask.get(i).copied().unwrap_or(false);
            let truth = c.truth.get(i).copied().unwrap_or(false);
            match (predicted, truth) {
                (true, true) => rerun::Color::from_rgb(40, 180, 60), // true positive
                (true, false) => rerun::Color::from_rgb(220, 40, 40), // false positive
                (false, true) => rerun::Color::from_rgb(40, 90, 230), // false negative
                (false, false) => rerun::Color::from_rgb(150, 150, 150),
            }
        })
        .collect();
    rec.log(
        "world/cloud",
        &rerun::Points3D::new(c.cloud.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]))
            .with_colors(colors)
            .with_radii([0.0015f32]),
    )
    .map_err(log_err)?;
    Ok(())
}

/// Grasps: the top candidates, and the executed one.
fn log_grasps(
    rec: &rerun::RecordingStream,
    path: &Path,
    trace: &EpisodeTrace,
    context: &RecordingContext,
) -> Result<()> {
    let log_err = |e: rerun::RecordingStreamError| rr_err(path, e);
    if !trace.candidates.is_empty() {
        rec.set_duration_secs(TIMELINE, trace.candidates_time);
        for (rank, g) in trace.candidates.iter().enumerate() {
            let chosen = trace.chosen == Some(rank);
            let (centers, halves) = candidate_boxes(context.hand, g);
            let entity = if chosen {
                "world/grasp/chosen".to_string()
            } else {
                format!("world/grasp/candidates/{rank}")
            };
            rec.log(entity.as_str(), &transform(&g.world_from_tcp))
                .map_err(log_err)?;
            let color = if chosen {
                rerun::Color::from_rgb(255, 200, 0)
            } else {
                rerun::Color::from_rgb(120, 120, 200)
            };
            rec.log(
                entity.as_str(),
                &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves).with_colors([color]),
            )
            .map_err(log_err)?;
        }
    }

    Ok(())
}

/// Contacts during the hold, grouped by the time they were sampled.
fn log_contacts(
    rec: &rerun::RecordingStream,
    path: &Path,
    trace: &EpisodeTrace,
    context: &RecordingContext,
) -> Result<()> {
    let log_err = |e: rerun::RecordingStreamError| rr_err(path, e);
    let mut by_time: Vec<(f64, Vec<&crate::stage::physics::Contact>)> = Vec::new();
    for (t, c) in &trace.contacts {
        match by_time.last_mut() {
            Some((tt, v)) if tt == t => v.push(c),
            _ => by_time.push((*t, vec![c])),
        }
    }
    for (t, contacts) in &by_time {
        rec.set_duration_secs(TIMELINE, *t);
        let color = |c: &crate::stage::physics::Contact| {
            if Some(c.part) == context.target_part {
                rerun::Color::from_rgb(40, 200, 60)
            } else {
                rerun::Color::from_rgb(230, 30, 30)
            }
        };
        let origins: Vec<[f32; 3]> = contacts
            .iter()
            .map(|c| [c.point.x as f32, c.point.y as f32, c.point.z as f32])
            .collect();
        let normals: Vec<[f32; 3]> = contacts
            .iter()
            .map(|c| {
                let n = c.normal_into_object * 0.02;
                [n.x as f32, n.y as f32, n.z as f32]
            })
            .collect();
        let colors: Vec<rerun::Color> = contacts.iter().map(|c| color(c)).collect();
        rec.log(
            "world/contacts",
            &rerun::Arrows3D::from_vectors(normals)
                .with_origins(origins)
                .with_colors(colors),
        )
        .map_err(log_err)?;
    }

    Ok(())
}

/// The verdict, at the end.
fn log_verdict(
    rec: &rerun::RecordingStream,
    path: &Path,
    record: &EpisodeRecord,
    trace: &EpisodeTrace,
) -> Result<()> {
    let log_err = |e: rerun::RecordingStreamError| rr_err(path, e);
    if let Some(f) = trace.frames.last() {
        rec.set_duration_secs(TIMELINE, f.time);
    }
    let verdict = match (&record.failure, &record.failure_detail) {
        (None, _) => "success".to_string(),
        (Some(f), Some(d)) => format!("{}: {d}", f.as_str()),
        (Some(f), None) => f.as_str().to_string(),
    };
    rec.log(
        "episode/verdict",
        &rerun::TextLog::new(verdict).with_level(if record.success {
            rerun::TextLogLevel::INFO
        } else {
            rerun::TextLogLevel::WARN
        }),
    )
    .map_err(log_err)?;
    Ok(())
}
