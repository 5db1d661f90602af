//! A grasp generator behind HTTP: partgrasp's grasp protocol, version 1 (`docs/grasp-protocol.md`,
//! `docs/grasp-openapi.yaml`), so a learned generator (GraspNet, Contact-GraspNet, DexGraspNet 2.0) runs in
//! the grasp loop from its own process. The wire types here are shared by the client
//! ([`RemoteGraspGenerator`]) and the server that serves the built-in generators (`partgrasp
//! serve-grasps`).
//!
//! `POST {url}/v1/grasps` carries what the robot has — the observed cloud (world frame, metres, z up),
//! the segmenter's mask, the camera pose and its depth image, the table height, the robot and its
//! gripper, a seed — and answers ranked grasps: a 6-DoF TCP pose, a width or a hand pre-shape, a score.
//! Numbers travel as JSON numbers written to round-trip (an f64 comes back bit for bit), the depth
//! image as base64 of little-endian f32. A server that cannot be reached or answers garbage is a
//! [`RemoteFault`] and a run error — never a grasp failure.

use std::sync::OnceLock;

use base64::Engine as _;
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{GraspCandidate, GraspGenerator, GraspRequest, HandGrasp, View};
use crate::base::error::{Error, RemoteFault, Result};
use crate::base::http::JsonClient;
use crate::base::math::Iso;
use crate::model::observation::{DepthFrame, Intrinsics, PartMask, PointCloud};

/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u32 = 1;

/// `[settings.remote_grasp]` of a scenario (used with `grasp = "remote"` / `--grasp remote`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteGraspSettings {
    /// Base URL of the server, e.g. `http://127.0.0.1:8766` (plain HTTP).
    pub url: String,
    /// Per request, connect to last byte (s).
    pub timeout_s: f64,
    /// Extra attempts after a failure that can pass (refused, timeout, 5xx).
    pub retries: u32,
    /// First back-off between attempts (s); doubles each retry.
    pub backoff_s: f64,
}

impl Default for RemoteGraspSettings {
    fn default() -> Self {
        RemoteGraspSettings {
            url: "http://127.0.0.1:8766".into(),
            timeout_s: 60.0,
            retries: 2,
            backoff_s: 0.2,
        }
    }
}

impl RemoteGraspSettings {
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        if !self.url.starts_with("http://") {
            return Err(("url", format!("an http:// URL, not {:?}", self.url)));
        }
        Ok(())
    }
}

/// Which grasp generator an episode uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum GraspKind {
    /// The robot's own: antipodal for a parallel jaw, dexterous for a hand.
    #[default]
    Builtin,
    /// A server speaking the grasp protocol (`[settings.remote_grasp]`).
    Remote,
}

/// The gripper as the server is told it: enough for a learned model to size its grasps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum GripperDescription {
    /// A two-finger gripper closing along the TCP frame's y axis, approaching along its z axis.
    ParallelJaw { max_width: f64 },
    /// A hand: a grasp gives full joint vectors in `joint_names` order (the arm's entries are ignored),
    /// and names one of `preshapes`.
    Dexterous {
        joint_names: Vec<String>,
        preshapes: Vec<String>,
    },
}

/// `first`: the generator's ranked grasps; `fallback`: more, from poses the first pass did not try
/// (asked only when none of the first could be planned).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pass {
    First,
    Fallback,
}

/// The depth image the cloud came from and the camera pose it was taken from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireView {
    /// world_from_camera as [x, y, z, qx, qy, qz, qw] (optical frame: z forward, y down).
    pub world_from_camera: [f64; 7],
    pub intrinsics: Intrinsics,
    /// Row-major depth along the optical axis (m; 0 = no depth), little-endian f32, base64.
    pub depth_f32le_base64: String,
}

/// `POST /v1/grasps`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireRequest {
    pub version: u32,
    pub robot: String,
    pub gripper: GripperDescription,
    pub pass: Pass,
    pub points: Vec<[f64; 3]>,
    pub mask: Vec<bool>,
    /// The camera's position (world), towards which normals point.
    pub viewpoint: [f64; 3],
    pub table_height: f64,
    pub seed: u64,
    #[serde(default)]
    pub view: Option<WireView>,
}

/// A dexterous grasp's hand part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireHand {
    pub preshape: String,
    pub open: Vec<f64>,
    pub grasp: Vec<f64>,
    pub closed: Vec<f64>,
    /// The final approach's direction (world).
    pub approach: [f64; 3],
}

/// One ranked grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireGrasp {
    /// world_from_tcp as [x, y, z, qx, qy, qz, qw].
    pub pose: [f64; 7],
    /// The opening to close from (m); a hand's grasps give 0.
    pub width: f64,
    pub score: f64,
    /// The two contact points the grasp was built on (world); informative.
    #[serde(default)]
    pub contacts: Option<[[f64; 3]; 2]>,
    #[serde(default)]
    pub hand: Option<WireHand>,
}

/// The answer: best first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WireAnswer {
    /// The generator's name (it appears in a record's `no_grasp` detail).
    pub generator: String,
    pub grasps: Vec<WireGrasp>,
}

pub fn pose_to_wire(p: &Iso) -> [f64; 7] {
    let t = p.translation.vector;
    let q = p.rotation.quaternion().coords;
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
}

/// A pose from the wire: a unit quaternion is taken as it is (so a pose round-trips bit for bit), one
/// within 10⁻³ of unit is normalized, anything else refused.
pub fn pose_from_wire(p: &[f64; 7]) -> std::result::Result<Iso, String> {
    if p.iter().any(|v| !v.is_finite()) {
        return Err(format!("pose {p:?} is not finite"));
    }
    let q = Quaternion::new(p[6], p[3], p[4], p[5]);
    let norm = q.norm();
    let rotation = if (norm - 1.0).abs() <= 1e-9 {
        UnitQuaternion::new_unchecked(q)
    } else if (norm - 1.0).abs() <= 1e-3 {
        UnitQuaternion::from_quaternion(q)
    } else {
        return Err(format!("pose quaternion has norm {norm}, not 1"));
    };
    Ok(Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        rotation,
    ))
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl WireRequest {
    /// The request for `req` (pass `pass`) to a server, for `robot` with `gripper`.
    pub fn new(req: &GraspRequest, robot: &str, gripper: &GripperDescription, pass: Pass) -> Self {
        let b64 = base64::engine::general_purpose::STANDARD;
        WireRequest {
            version: PROTOCOL_VERSION,
            robot: robot.to_string(),
            gripper: gripper.clone(),
            pass,
            points: req.cloud.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
            mask: req.mask.mask.clone(),
            viewpoint: [req.viewpoint.x, req.viewpoint.y, req.viewpoint.z],
            table_height: req.table_height,
            seed: req.seed,
            view: req.view.map(|v| {
                let bytes: Vec<u8> = v.frame.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
                WireView {
                    world_from_camera: pose_to_wire(&v.world_from_camera),
                    intrinsics: v.frame.intrinsics,
                    depth_f32le_base64: b64.encode(bytes),
                }
            }),
        }
    }

    /// What a server needs to run a generator on this request, checked: one mask entry per point,
    /// finite numbers, a depth image of the size its intrinsics say.
    pub fn decode(&self) -> std::result::Result<DecodedRequest, String> {
        if self.mask.len() != self.points.len() {
            return Err(format!(
                "{} mask entries for {} points",
                self.mask.len(),
                self.points.len()
            ));
        }
        if let Some(i) = self.points.iter().position(|p| !finite3(p)) {
            return Err(format!("point {i} is not finite"));
        }
        if !finite3(&self.viewpoint) || !self.table_height.is_finite() {
            return Err("viewpoint and table_height must be finite".into());
        }
        let view = match &self.view {
            None => None,
            Some(v) => Some(decode_view(v)?),
        };
        Ok(DecodedRequest {
            cloud: PointCloud {
                points: self
                    .points
                    .iter()
                    .map(|p| Point3::new(p[0], p[1], p[2]))
                    .collect(),
            },
            mask: PartMask {
                mask: self.mask.clone(),
            },
            viewpoint: Point3::new(self.viewpoint[0], self.viewpoint[1], self.viewpoint[2]),
            table_height: self.table_height,
            view,
            seed: self.seed,
        })
    }
}

/// The largest depth image a request may carry (pixels): the D415's largest mode is 1280 × 720.
const MAX_PIXELS: usize = 4096 * 4096;

fn decode_view(v: &WireView) -> std::result::Result<(DepthFrame, Iso), String> {
    let k = &v.intrinsics;
    let pixels = k
        .width
        .checked_mul(k.height)
        .filter(|&n| n > 0 && n <= MAX_PIXELS);
    let Some(pixels) = pixels else {
        return Err(format!("a {} × {} depth image", k.width, k.height));
    };
    if ![k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite()) || k.fx <= 0.0 || k.fy <= 0.0 {
        return Err("intrinsics must be finite, with positive focal lengths".into());
    }
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(&v.depth_f32le_base64)
        .map_err(|e| format!("depth_f32le_base64: {e}"))?;
    if bytes.len() != 4 * pixels {
        return Err(format!(
            "depth_f32le_base64 holds {} bytes for {pixels} pixels",
            bytes.len()
        ));
    }
    let depth: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if depth.iter().any(|d| !d.is_finite() || *d < 0.0) {
        return Err("depth must be finite and ≥ 0".into());
    }
    Ok((
        DepthFrame {
            intrinsics: *k,
            depth,
        },
        pose_from_wire(&v.world_from_camera)?,
    ))
}

/// A request's data as a generator takes it.
pub struct DecodedRequest {
    pub cloud: PointCloud,
    pub mask: PartMask,
    pub viewpoint: Point3<f64>,
    pub table_height: f64,
    pub view: Option<(DepthFrame, Iso)>,
    pub seed: u64,
}

impl DecodedRequest {
    pub fn request(&self) -> GraspRequest<'_> {
        GraspRequest {
            cloud: &self.cloud,
            mask: &self.mask,
            viewpoint: self.viewpoint,
            table_height: self.table_height,
            view: self.view.as_ref().map(|(frame, pose)| View {
                frame,
                world_from_camera: *pose,
            }),
            seed: self.seed,
        }
    }
}

impl WireGrasp {
    pub fn new(c: &GraspCandidate) -> Self {
        let p3 = |p: &Point3<f64>| [p.x, p.y, p.z];
        WireGrasp {
            pose: pose_to_wire(&c.world_from_tcp),
            width: c.width,
            score: c.score,
            contacts: Some([p3(&c.contacts[0]), p3(&c.contacts[1])]),
            hand: c.hand.as_ref().map(|h| WireHand {
                preshape: h.preshape.clone(),
                open: h.open.clone(),
                grasp: h.grasp.clone(),
                closed: h.closed.clone(),
                approach: [h.approach.x, h.approach.y, h.approach.z],
            }),
        }
    }

    /// The grasp, checked against the gripper it was asked for.
    pub fn candidate(
        &self,
        gripper: &GripperDescription,
    ) -> std::result::Result<GraspCandidate, String> {
        let world_from_tcp = pose_from_wire(&self.pose)?;
        if !(self.width.is_finite() && self.score.is_finite()) {
            return Err("width and score must be finite".into());
        }
        let contacts = match &self.contacts {
            Some(c) if finite3(&c[0]) && finite3(&c[1]) => c.map(|p| Point3::new(p[0], p[1], p[2])),
            Some(_) => return Err("contacts must be finite".into()),
            // A server that does not say: both at the TCP.
            None => [Point3::from(world_from_tcp.translation.vector); 2],
        };
        let hand = match (gripper, &self.hand) {
            (GripperDescription::ParallelJaw { max_width }, None) => {
                if !(0.0..=*max_width).contains(&self.width) {
                    return Err(format!("width {} outside [0, {max_width}]", self.width));
                }
                None
            }
            (
                GripperDescription::Dexterous {
                    joint_names,
                    preshapes,
                },
                Some(h),
            ) => Some(hand_from_wire(h, joint_names.len(), preshapes)?),
            (GripperDescription::ParallelJaw { .. }, Some(_)) => {
                return Err("a parallel-jaw grasp carries no `hand`".into())
            }
            (GripperDescription::Dexterous { .. }, None) => {
                return Err("a dexterous grasp needs `hand`".into())
            }
        };
        Ok(GraspCandidate {
            world_from_tcp,
            width: self.width,
            score: self.score,
            contacts,
            hand,
        })
    }
}

fn hand_from_wire(
    h: &WireHand,
    joints: usize,
    preshapes: &[String],
) -> std::result::Result<HandGrasp, String> {
    if !preshapes.contains(&h.preshape) {
        return Err(format!(
            "pre-shape `{}` is not one of {preshapes:?}",
            h.preshape
        ));
    }
    for (name, v) in [
        ("open", &h.open),
        ("grasp", &h.grasp),
        ("closed", &h.closed),
    ] {
        if v.len() != joints || v.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "hand.{name} needs {joints} finite joint values, not {}",
                v.len()
            ));
        }
    }
    let approach = Vector3::new(h.approach[0], h.approach[1], h.approach[2]);
    if !finite3(&h.approach) || approach.norm() < 1e-9 {
        return Err("hand.approach must be a finite, non-zero direction".into());
    }
    Ok(HandGrasp {
        preshape: h.preshape.clone(),
        open: h.open.clone(),
        grasp: h.grasp.clone(),
        closed: h.closed.clone(),
        approach,
    })
}

/// A 2xx answer to a request for `gripper`: the grasps, or how it is wrong.
pub fn parse_answer(
    text: &str,
    gripper: &GripperDescription,
) -> std::result::Result<(String, Vec<GraspCandidate>), (RemoteFault, String)> {
    let answer: WireAnswer = serde_json::from_str(text).map_err(|e| {
        (
            RemoteFault::MalformedResponse,
            format!("expected {{\"generator\": \"…\", \"grasps\": [...]}}: {e}"),
        )
    })?;
    let grasps = answer
        .grasps
        .iter()
        .enumerate()
        .map(|(i, g)| {
            g.candidate(gripper)
                .map_err(|m| (RemoteFault::InvalidGrasp, format!("grasp {i}: {m}")))
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok((answer.generator, grasps))
}

/// The client: one per episode.
pub struct RemoteGraspGenerator {
    url: String,
    client: JsonClient,
    robot: String,
    gripper: GripperDescription,
    /// The generator's name as its server gave it.
    announced: OnceLock<String>,
}

impl RemoteGraspGenerator {
    pub fn new(settings: &RemoteGraspSettings, robot: &str, gripper: GripperDescription) -> Self {
        RemoteGraspGenerator {
            url: settings.url.clone(),
            client: JsonClient::new(
                &settings.url,
                settings.timeout_s,
                settings.retries,
                settings.backoff_s,
            ),
            robot: robot.to_string(),
            gripper,
            announced: OnceLock::new(),
        }
    }

    fn ask(&self, request: &GraspRequest, pass: Pass) -> Result<Vec<GraspCandidate>> {
        let fault = |kind: RemoteFault, message: String| Error::RemoteGrasp {
            url: self.url.clone(),
            fault: kind,
            message,
        };
        let body = serde_json::to_vec(&WireRequest::new(request, &self.robot, &self.gripper, pass))
            .map_err(|e| fault(RemoteFault::Transport, format!("encoding the request: {e}")))?;
        let (name, grasps) = self
            .client
            .post("/v1/grasps", &body, |text| {
                parse_answer(text, &self.gripper)
            })
            .map_err(|(kind, message)| fault(kind, message))?;
        let _ = self.announced.set(name);
        Ok(grasps)
    }
}

impl GraspGenerator for RemoteGraspGenerator {
    fn name(&self) -> &str {
        self.announced.get().map_or("remote", String::as_str)
    }

    fn generate(&self, request: &GraspRequest) -> Result<Vec<GraspCandidate>> {
        self.ask(request, Pass::First)
    }

    fn generate_fallback(&self, request: &GraspRequest) -> Result<Vec<GraspCandidate>> {
        self.ask(request, Pass::Fallback)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_round_trips_bit_for_bit() {
        let p = Isometry3::from_parts(
            Translation3::new(0.1234567890123, -0.5, 0.75),
            UnitQuaternion::from_euler_angles(0.3, -1.1, 2.9),
        );
        let back = pose_from_wire(&pose_to_wire(&p)).unwrap();
        assert_eq!(pose_to_wire(&back), pose_to_wire(&p));
        let json = serde_json::to_string(&pose_to_wire(&p)).unwrap();
        let parsed: [f64; 7] = serde_json::from_str(&json).unwrap();
        assert_eq!(parsed, pose_to_wire(&p));
        assert!(pose_from_wire(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]).is_err());
        assert!(pose_from_wire(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]).is_err());
    }

    #[test]
    fn grasps_are_checked_against_the_gripper() {
        let jaw = GripperDescription::ParallelJaw { max_width: 0.08 };
        let g = WireGrasp {
            pose: [0.0, 0.0, 0.8, 0.0, 0.0, 0.0, 1.0],
            width: 0.05,
            score: 1.0,
            contacts: None,
            hand: None,
        };
        assert!(g.candidate(&jaw).is_ok());
        let wide = WireGrasp {
            width: 0.2,
            ..g.clone()
        };
        assert!(wide.candidate(&jaw).unwrap_err().contains("width"));
        let hand = GripperDescription::Dexterous {
            joint_names: vec!["a".into(), "b".into()],
            preshapes: vec!["wrap".into()],
        };
        assert!(g.candidate(&hand).unwrap_err().contains("needs `hand`"));
        let text = r#"{"generator": "x", "grasps": [{"pose": [0,0,0,0,0,0,1], "width": 0.5, "score": 1}]}"#;
        let (fault, _) = parse_answer(text, &jaw).unwrap_err();
        assert_eq!(fault, RemoteFault::InvalidGrasp);
        let (fault, _) = parse_answer("{\"grasps\": 3}", &jaw).unwrap_err();
        assert_eq!(fault, RemoteFault::MalformedResponse);
    }
}
