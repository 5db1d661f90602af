//! `partgrasp serve-grasps`: the built-in grasp generators behind partgrasp's grasp protocol
//! (`docs/grasp-protocol.md`), with the robots and generator settings of a scenario — so a run with
//! `--grasp remote` against it gives the records the built-in generators give, and a lab can check its
//! own server against the same requests. The protocol's one request ([`answer`]) is kept apart from the
//! HTTP server (`tools::serve`, shared with `serve-segmenter`), so it is tested without sockets.

use std::io::Read as _;
use std::path::Path;
use std::sync::Arc;

use crate::base::error::Result;
use crate::episode::{grasp_generator, gripper_description};
use crate::run::scenario::Scenario;
use crate::stage::grasp::remote::{Pass, WireAnswer, WireGrasp, WireRequest, PROTOCOL_VERSION};

use super::serve::{Handler, Protocol, ServeConfig};

fn error(status: u16, message: String) -> (u16, String) {
    (status, serde_json::json!({ "error": message }).to_string())
}

/// The server side of one request: `(status, JSON body)`. Reads at most `max_body` bytes of `body`.
pub fn answer(
    scenario: &Scenario,
    method: &str,
    path: &str,
    body: &mut dyn std::io::Read,
    max_body: u64,
) -> (u16, String) {
    match (method, path) {
        ("GET", "/v1/health") => {
            let robots: serde_json::Map<String, serde_json::Value> = scenario
                .rigs
                .iter()
                .map(|(name, rig)| {
                    (
                        name.clone(),
                        grasp_generator(rig, &scenario.settings).name().into(),
                    )
                })
                .collect();
            let health = serde_json::json!({ "status": "ok", "protocol": PROTOCOL_VERSION, "robots": robots });
            (200, health.to_string())
        }
        ("POST", "/v1/grasps") => {
            let mut text = String::new();
            if let Err(e) = body
                .take(max_body.saturating_add(1))
                .read_to_string(&mut text)
            {
                return error(400, format!("cannot read the body: {e}"));
            }
            if text.len() as u64 > max_body {
                return error(
                    413,
                    format!("the body is over {max_body} bytes (serve-grasps --max-body-mb)"),
                );
            }
            grasps(scenario, &text)
        }
        _ => error(
            404,
            format!("no route {method} {path} (POST /v1/grasps, GET /v1/health)"),
        ),
    }
}

fn grasps(scenario: &Scenario, text: &str) -> (u16, String) {
    let req: WireRequest = match serde_json::from_str(text) {
        Ok(r) => r,
        Err(e) => {
            return error(
                400,
                format!("not a grasp request (docs/grasp-protocol.md): {e}"),
            )
        }
    };
    if req.version != PROTOCOL_VERSION {
        return error(
            422,
            format!(
                "protocol version {}, this server speaks {PROTOCOL_VERSION}",
                req.version
            ),
        );
    }
    let Some(rig) = scenario.rigs.get(&req.robot) else {
        let known: Vec<&String> = scenario.rigs.keys().collect();
        return error(
            422,
            format!("robot `{}` is not one of {known:?}", req.robot),
        );
    };
    if req.gripper != gripper_description(rig) {
        return error(422, format!("the gripper sent is not {}'s", req.robot));
    }
    let decoded = match req.decode() {
        Ok(d) => d,
        Err(m) => return error(400, m),
    };
    let generator = grasp_generator(rig, &scenario.settings);
    let request = decoded.request();
    let found = match req.pass {
        Pass::First => generator.generate(&request),
        Pass::Fallback => generator.generate_fallback(&request),
    };
    match found {
        Ok(candidates) => {
            let answer = WireAnswer {
                generator: generator.name().to_string(),
                grasps: candidates.iter().map(WireGrasp::new).collect(),
            };
            match serde_json::to_string(&answer) {
                Ok(json) => (200, json),
                Err(e) => error(500, format!("encoding the answer: {e}")),
            }
        }
        Err(e) => error(500, e.to_string()),
    }
}

/// Serves the built-in generators of `scenario`'s robots, with its settings, on `listen`.
pub fn serve(scenario: &Path, listen: &str, config: &ServeConfig) -> Result<()> {
    let loaded = Arc::new(Scenario::load_without_models(scenario)?);
    let max_body = config.limits.max_body_bytes;
    let handler: Arc<Handler> =
        Arc::new(move |method, path, body| answer(&loaded, method, path, body, max_body));
    let protocol = Protocol {
        name: "serve-grasps",
        route: "/v1/grasps",
        banner: format!(
            "serving the built-in grasp generators of {}",
            scenario.display()
        ),
    };
    super::serve::serve_with(listen, config, protocol, handler)
}
