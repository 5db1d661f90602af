//! A segmenter behind HTTP: the client side of partgrasp's segmenter protocol (`docs/segmenter-protocol.md`,
//! `docs/segmenter-openapi.yaml`), so the official UniPart, Find3D or any model can run in the grasp loop
//! from its own process, language and machine.
//!
//! `POST {url}/v1/segment` with `{"points": [[x, y, z], …], "prompts": ["…"]}` (metres, world frame, z up)
//! answers `{"scores": [[s, …]]}`: one score in [0, 1] per point per prompt. The client sends one prompt
//! per episode, retries what can pass (connection refused, timeouts, HTTP 5xx) with a doubling back-off,
//! and classifies what went wrong ([`RemoteFault`]) so a broken server is a `segmenter_fault`, not a
//! grasp failure.

use serde::{Deserialize, Serialize};

use super::{PartMask, PartSegmenter, Prompt};
pub use crate::base::error::RemoteFault;
use crate::base::error::{Error, Result};
use crate::base::http::JsonClient;
use crate::model::observation::PointCloud;

/// `[settings.remote_segmenter]` of a scenario (used when `segmenter = "remote"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteSettings {
    /// Base URL of the server, e.g. `http://127.0.0.1:8765` (plain HTTP).
    pub url: String,
    /// Per request, connect to last byte (s).
    pub timeout_s: f64,
    /// Extra attempts after a failure that can pass (refused, timeout, 5xx).
    pub retries: u32,
    /// First back-off between attempts (s); doubles each retry.
    pub backoff_s: f64,
    /// A point is in the mask when its score exceeds this.
    pub threshold: f64,
}

impl Default for RemoteSettings {
    fn default() -> Self {
        RemoteSettings {
            url: "http://127.0.0.1:8765".into(),
            timeout_s: 30.0,
            retries: 2,
            backoff_s: 0.2,
            threshold: 0.5,
        }
    }
}

impl RemoteSettings {
    pub fn validate(&self) -> std::result::Result<(), (&'static str, String)> {
        if !(self.url.starts_with("http://")) {
            return Err(("url", format!("an http:// URL, not {:?}", self.url)));
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return Err(("timeout_s", "a positive number of seconds".into()));
        }
        if !(self.backoff_s.is_finite() && self.backoff_s >= 0.0) {
            return Err(("backoff_s", "a number of seconds ≥ 0".into()));
        }
        if !(0.0..1.0).contains(&self.threshold) {
            return Err(("threshold", "a number in [0, 1)".into()));
        }
        Ok(())
    }
}

#[derive(Serialize)]
struct SegmentRequest<'a> {
    points: Vec<[f32; 3]>,
    prompts: &'a [&'a str],
}

#[derive(Deserialize)]
struct SegmentResponse {
    scores: Vec<Vec<f64>>,
}

/// A server's 2xx answer for `n` points and `prompts` prompts: the scores, or how it is wrong.
pub fn parse_answer(
    text: &str,
    n: usize,
    prompts: usize,
) -> std::result::Result<Vec<Vec<f64>>, (RemoteFault, String)> {
    let parsed: SegmentResponse = serde_json::from_str(text).map_err(|e| {
        (
            RemoteFault::MalformedResponse,
            format!("expected {{\"scores\": [[…]]}}: {e}"),
        )
    })?;
    if parsed.scores.len() != prompts {
        return Err((
            RemoteFault::WrongPointCount,
            format!(
                "{} score lists for {prompts} prompt(s)",
                parsed.scores.len()
            ),
        ));
    }
    for s in &parsed.scores {
        if s.len() != n {
            return Err((
                RemoteFault::WrongPointCount,
                format!("{} scores for {n} points", s.len()),
            ));
        }
        if let Some((i, v)) = s
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && (0.0..=1.0).contains(*v)))
        {
            return Err((
                RemoteFault::InvalidScores,
                format!("score {v} at point {i} (expected a number in [0, 1])"),
            ));
        }
    }
    Ok(parsed.scores)
}

/// The HTTP client backend.
pub struct RemoteSegmenter {
    settings: RemoteSettings,
    client: JsonClient,
}

impl RemoteSegmenter {
    pub fn new(settings: RemoteSettings) -> Self {
        let client = JsonClient::new(
            &settings.url,
            settings.timeout_s,
            settings.retries,
            settings.backoff_s,
        );
        RemoteSegmenter { settings, client }
    }

    pub fn settings(&self) -> &RemoteSettings {
        &self.settings
    }

    /// Scores in [0, 1] per point for each prompt, retrying transient faults.
    pub fn scores(&self, cloud: &PointCloud, prompts: &[&str]) -> Result<Vec<Vec<f64>>> {
        let req = SegmentRequest {
            points: cloud
                .points
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                .collect(),
            prompts,
        };
        let fault = |kind: RemoteFault, message: String| Error::RemoteSegmenter {
            url: self.settings.url.clone(),
            fault: kind,
            message,
        };
        let body = serde_json::to_vec(&req)
            .map_err(|e| fault(RemoteFault::Transport, format!("encoding the request: {e}")))?;
        self.client
            .post("/v1/segment", &body, |text| {
                parse_answer(text, cloud.len(), prompts.len())
            })
            .map_err(|(kind, message)| fault(kind, message))
    }
}

impl PartSegmenter for RemoteSegmenter {
    fn name(&self) -> &str {
        "remote"
    }

    fn segment(&self, cloud: &PointCloud, prompt: &Prompt) -> Result<PartMask> {
        let scores = self.scores(cloud, &[prompt.text.as_str()])?;
        Ok(PartMask {
            mask: scores[0]
                .iter()
                .map(|&s| s > self.settings.threshold)
                .collect(),
        })
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ServeRequest {
    points: Vec<[f32; 3]>,
    #[serde(default)]
    normals: Option<Vec<[f32; 3]>>,
    prompts: Vec<String>,
}

/// What one request may ask of `serve-segmenter`; beyond either it is answered 413 without being
/// segmented. The defaults are far above what partgrasp sends (1 000–6 000 points of ~35 bytes of JSON
/// each, docs/segmenter-protocol.md; 100 000 points with normals are ~8 MB) and far below what exhausts
/// a machine: a body's bytes are read into memory, and the model's time and memory grow with the points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServeLimits {
    pub max_body_bytes: u64,
    pub max_points: usize,
}

impl Default for ServeLimits {
    fn default() -> Self {
        ServeLimits {
            max_body_bytes: 16 << 20,
            max_points: 100_000,
        }
    }
}

/// [`serve_one_limited`] with the default [`ServeLimits`].
pub fn serve_one(
    seg: &super::unipart::NativeSegmenter,
    method: &str,
    path: &str,
    body: &mut dyn std::io::Read,
) -> (u16, String) {
    serve_one_limited(seg, method, path, body, &ServeLimits::default())
}

/// A 413 answer: the body or the cloud is over the limits.
fn too_large(what: String) -> (u16, String) {
    (413, serde_json::json!({ "error": what }).to_string())
}

/// The server side of the protocol for one request (`partgrasp serve-segmenter`): `(status, JSON body)`.
/// Kept apart from the HTTP library so it is tested without sockets. Reads at most
/// `limits.max_body_bytes` of the body.
pub fn serve_one_limited(
    seg: &super::unipart::NativeSegmenter,
    method: &str,
    path: &str,
    body: &mut dyn std::io::Read,
    limits: &ServeLimits,
) -> (u16, String) {
    use std::io::Read as _;
    let err = |status: u16, m: String| (status, serde_json::json!({ "error": m }).to_string());
    match (method, path) {
        ("GET", "/v1/health") => (
            200,
            serde_json::json!({ "status": "ok", "model": seg.dir().display().to_string() })
                .to_string(),
        ),
        ("POST", "/v1/segment") => {
            let mut text = String::new();
            if let Err(e) = std::io::Read::take(&mut *body, limits.max_body_bytes.saturating_add(1))
                .read_to_string(&mut text)
            {
                return err(400, format!("cannot read the body: {e}"));
            }
            if text.len() as u64 > limits.max_body_bytes {
                return too_large(format!(
                    "the body is over {} bytes (serve-segmenter --max-body-mb)",
                    limits.max_body_bytes
                ));
            }
            let req: ServeRequest = match serde_json::from_str(&text) {
                Ok(r) => r,
                Err(e) => {
                    return err(
                        400,
                        format!(
                            "expected {{\"points\": [[x, y, z], …], \"prompts\": [\"…\"]}}: {e}"
                        ),
                    )
                }
            };
            if req
                .normals
                .as_ref()
                .is_some_and(|n| n.len() != req.points.len())
            {
                return err(400, "`normals` must have one entry per point".into());
            }
            if req.prompts.is_empty() {
                return err(400, "`prompts` is empty".into());
            }
            if req.points.len() > limits.max_points {
                return too_large(format!(
                    "{} points, more than {} (serve-segmenter --max-points)",
                    req.points.len(),
                    limits.max_points
                ));
            }
            if let Some(i) = req
                .points
                .iter()
                .position(|p| p.iter().any(|v| !v.is_finite()))
            {
                return err(400, format!("point {i} is not finite"));
            }
            let mut scores = Vec::with_capacity(req.prompts.len());
            for p in &req.prompts {
                if let Err(e) = super::Prompt::parse(p) {
                    return err(422, e.to_string());
                }
                match seg.scores(&req.points, p) {
                    Ok(s) => scores.push(s),
                    // A prompt the model has no embedding for while no encoder is installed: the
                    // request cannot be served as asked (the server never installs while serving).
                    Err(e @ Error::TextEncoder { .. }) => return err(422, e.to_string()),
                    Err(e) => return err(500, e.to_string()),
                }
            }
            (200, serde_json::json!({ "scores": scores }).to_string())
        }
        _ => err(
            404,
            format!("no route {method} {path} (POST /v1/segment, GET /v1/health)"),
        ),
    }
}
