//! Writing what the camera saw so users can open it elsewhere: the depth image as a 16-bit PNG in the
//! camera's depth units (the RealSense convention: value × depth unit = metres, 0 = no depth; `png`
//! crate), an IR image as an 8-bit PNG, and point clouds as binary PLY (Open3D, CloudCompare, MeshLab)
//! and PCD (PCL). PLY and PCD are written here: each is a text header and packed little-endian records,
//! fewer lines than adapting a crate's generic property model.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use nalgebra::Point3;

use super::{DepthFrame, StereoRig};
use crate::base::error::{Error, Result};

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

fn png_err(path: &Path) -> impl Fn(png::EncodingError) -> Error + '_ {
    move |e| Error::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    }
}

/// The depth image as 16-bit grey PNG: round(z / depth_unit), saturating at 65535.
pub fn write_depth_png(path: &Path, frame: &DepthFrame, rig: &StereoRig) -> Result<()> {
    let k = frame.intrinsics;
    let mut bytes = Vec::with_capacity(k.width * k.height * 2);
    for &z in &frame.depth {
        let units = (z as f64 / rig.depth_unit).round().clamp(0.0, 65535.0) as u16;
        bytes.extend_from_slice(&units.to_be_bytes()); // PNG stores 16-bit samples big-endian
    }
    write_png(path, k.width, k.height, png::BitDepth::Sixteen, &bytes)
}

/// An 8-bit grey image (the IR views of the active-stereo model).
pub fn write_grey_png(path: &Path, width: usize, height: usize, pixels: &[u8]) -> Result<()> {
    write_png(path, width, height, png::BitDepth::Eight, pixels)
}

/// An 8-bit RGB image, row-major `[r, g, b]` triples (`partgrasp objects show`).
pub fn write_rgb_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    encode_png(
        path,
        width,
        height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        rgb,
    )
}

fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<()> {
    encode_png(path, width, height, png::ColorType::Grayscale, depth, data)
}

fn encode_png(
    path: &Path,
    width: usize,
    height: usize,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<()> {
    let file = File::create(path).map_err(write_err(path))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().map_err(png_err(path))?;
    writer.write_image_data(data).map_err(png_err(path))?;
    writer.finish().map_err(png_err(path))
}

/// Reads a 16-bit depth PNG back into metres (for round-trip checks and user tooling).
pub fn read_depth_png(path: &Path, depth_unit: f64) -> Result<(usize, usize, Vec<f32>)> {
    let file = File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let bad = |m: String| Error::invalid(path, "image", m);
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .map_err(|e| bad(format!("a readable PNG ({e})")))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| bad(format!("a readable PNG ({e})")))?;
    if info.bit_depth != png::BitDepth::Sixteen || info.color_type != png::ColorType::Grayscale {
        return Err(bad("a 16-bit greyscale depth image".into()));
    }
    let depth = buf[..info.buffer_size()]
        .chunks_exact(2)
        .map(|b| (u16::from_be_bytes([b[0], b[1]]) as f64 * depth_unit) as f32)
        .collect();
    Ok((info.width as usize, info.height as usize, depth))
}

/// A point cloud as binary little-endian PLY: `x y z` (float) and, when given, an `int part` per point
/// (−1 for none) — ground truth, for the user's eyes only.
pub fn write_ply(path: &Path, points: &[Point3<f64>], parts: Option<&[Option<u16>]>) -> Result<()> {
    let file = File::create(path).map_err(write_err(path))?;
    let mut out = BufWriter::new(file);
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment partgrasp point cloud, world frame, metres\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
        points.len()
    );
    if parts.is_some() {
        header.push_str("property int part\n");
    }
    header.push_str("end_header\n");
    let mut bytes = header.into_bytes();
    for (i, p) in points.iter().enumerate() {
        for c in [p.x, p.y, p.z] {
            bytes.extend_from_slice(&(c as f32).to_le_bytes());
        }
        if let Some(parts) = parts {
            let id = parts.get(i).copied().flatten().map_or(-1, |p| p as i32);
            bytes.extend_from_slice(&id.to_le_bytes());
        }
    }
    out.write_all(&bytes).map_err(write_err(path))?;
    out.flush().map_err(write_err(path))
}

/// The same cloud as binary PCD v0.7 (PCL).
pub fn write_pcd(path: &Path, points: &[Point3<f64>]) -> Result<()> {
    let file = File::create(path).map_err(write_err(path))?;
    let mut out = BufWriter::new(file);
    let n = points.len();
    let mut bytes = format!(
        "# .PCD v0.7 - partgrasp point cloud, world frame, metres\nVERSION 0.7\nFIELDS x y z\n\
         SIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n\
         POINTS {n}\nDATA binary\n"
    )
    .into_bytes();
    for p in points {
        for c in [p.x, p.y, p.z] {
            bytes.extend_from_slice(&(c as f32).to_le_bytes());
        }
    }
    out.write_all(&bytes).map_err(write_err(path))?;
    out.flush().map_err(write_err(path))
}

/// Everything one capture produced, written to `dir`: `depth.png` (16-bit, depth units), `cloud.ply`
/// (the cloud the segmenter got, with the true part per point), `view.ply` (every valid pixel in the
/// world frame, before crop and downsampling), `camera.json` (intrinsics, pose, units) and any
/// intermediate images (`ir_left.png`, `ir_right.png`).
pub struct CaptureFiles<'a> {
    pub frame: &'a DepthFrame,
    pub rig: &'a StereoRig,
    pub views: &'a [super::GreyImage],
    pub cloud: &'a super::PointCloud,
    pub truth: &'a super::GroundTruth,
    pub world_from_camera: &'a crate::base::math::Iso,
}

impl CaptureFiles<'_> {
    pub fn write(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>> {
        std::fs::create_dir_all(dir).map_err(write_err(dir))?;
        let mut written = Vec::new();
        let path = dir.join("depth.png");
        write_depth_png(&path, self.frame, self.rig)?;
        written.push(path);
        for view in self.views {
            let path = dir.join(format!("{}.png", view.name));
            write_grey_png(&path, view.width, view.height, &view.pixels)?;
            written.push(path);
        }
        let path = dir.join("cloud.ply");
        write_ply(&path, &self.cloud.points, Some(&self.truth.part_of_point))?;
        written.push(path);
        let k = self.frame.intrinsics;
        let view_points: Vec<Point3<f64>> = self
            .frame
            .depth
            .iter()
            .enumerate()
            .filter(|(_, z)| **z > 0.0)
            .map(|(i, &z)| self.world_from_camera * k.point_at(i % k.width, i / k.width, z as f64))
            .collect();
        let path = dir.join("view.ply");
        write_ply(&path, &view_points, None)?;
        written.push(path);
        let t = self.world_from_camera.translation.vector;
        let q = self.world_from_camera.rotation.coords;
        let camera = serde_json::json!({
            "intrinsics": k,
            "depth_unit_m": self.rig.depth_unit,
            "baseline_m": self.rig.baseline,
            "min_z_m": self.rig.min_z(),
            "max_z_m": self.rig.max_z(),
            "world_from_camera": { "xyz": [t.x, t.y, t.z], "qxyzw": [q.x, q.y, q.z, q.w] },
            "optical_frame": "z forward, x right, y down (left imager)",
        });
        let path = dir.join("camera.json");
        std::fs::write(
            &path,
            serde_json::to_string_pretty(&camera).unwrap_or_default(),
        )
        .map_err(write_err(&path))?;
        written.push(path);
        Ok(written)
    }
}
