//! `partgrasp serve-segmenter`: the native model behind partgrasp's HTTP segmenter protocol
//! (`docs/segmenter-protocol.md`). The protocol itself ([`crate::stage::segment::remote::serve_one`]) is
//! kept apart from the HTTP library, so it is tested without sockets; this is the server around it.
//!
//! Why hyper on a small tokio runtime (and not tiny_http, which it replaces): no request may take the
//! process down or hold it. tiny_http served one request at a time (a client sending a byte a second
//! blocked `/v1/health`) and discarded an unread body by allocating its announced `Content-Length`
//! (10¹² aborted the process). Here:
//! - a body announced over `--max-body-mb` is answered 413 unread; any body is read through a limit
//!   (never more than the limit is buffered) and within `--read-timeout-s`, else 408; headers too;
//! - health checks and errors are answered on the I/O threads; segmentations run on `--workers` blocking
//!   threads; at most `--max-inflight` requests hold a body at once (being read, waiting for a worker or
//!   segmented), so bodies take at most `max_inflight × max body` of memory (512 MiB by default); the
//!   next one is answered 503 with `Retry-After` (the client retries 5xx);
//! - at most `--max-connections` connections are open; one more is closed as soon as it is accepted;
//! - nothing is installed while serving: a prompt with no stored embedding uses the text encoder only if
//!   it is already installed (`--install-encoder` installs it before the server starts), else it is
//!   answered 422.

use std::convert::Infallible;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use http_body_util::{BodyExt, Full, Limited};
use hyper::body::{Bytes, Incoming};
use hyper::header::{HeaderValue, CONNECTION, CONTENT_LENGTH, CONTENT_TYPE, RETRY_AFTER};
use hyper::{Request, Response, StatusCode};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::sync::Semaphore;

use crate::base::error::{Error, Result};
use crate::stage::segment::remote::{serve_one_limited, ServeLimits};
use crate::stage::segment::unipart::NativeSegmenter;

/// How `serve-segmenter` bounds what its clients can make it do.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeConfig {
    /// What one request may ask (body bytes, points).
    pub limits: ServeLimits,
    /// Segmentations at once.
    pub workers: usize,
    /// Requests holding a body at once (read, waiting or segmented); one more is answered 503.
    pub max_inflight: usize,
    /// Open connections; one more is closed on accept.
    pub max_connections: usize,
    /// Headers, and then the body, must each arrive within this.
    pub read_timeout: Duration,
    /// Install the text encoder (pip) before serving when it is not in the cache.
    pub install_encoder: bool,
}

impl Default for ServeConfig {
    fn default() -> Self {
        let workers = std::thread::available_parallelism().map_or(2, |n| n.get());
        ServeConfig {
            limits: ServeLimits::default(),
            workers,
            max_inflight: 32,
            max_connections: 512,
            read_timeout: Duration::from_secs(30),
            install_encoder: false,
        }
    }
}

/// One request's answer from a protocol: method, path and body in, `(status, JSON)` out.
pub type Handler = dyn Fn(&str, &str, &mut dyn std::io::Read) -> (u16, String) + Send + Sync;

struct State {
    handler: Arc<Handler>,
    /// The route that reads a body and runs on a worker (`/v1/segment`, `/v1/grasps`).
    route: &'static str,
    /// The command, for messages (`serve-segmenter`).
    name: &'static str,
    max_body_bytes: u64,
    /// Requests holding a body (being read, waiting or segmented): `max_inflight`.
    slots: Arc<Semaphore>,
    /// Segmentations running: `workers`.
    workers: Arc<Semaphore>,
    read_timeout: Duration,
}

fn serve_err(message: String) -> Error {
    Error::Segmenter {
        segmenter: "serve-segmenter".into(),
        message,
    }
}

/// Serves `model` on `listen` (host:port; port 0 picks a free one, printed on stderr) until the process
/// ends.
pub fn serve(model: &Path, listen: &str, config: &ServeConfig) -> Result<()> {
    check_config(config)?;
    let seg = Arc::new(NativeSegmenter::load_installed_only(model)?);
    prepare_encoder(&seg, config.install_encoder)?;
    let limits = config.limits;
    let handler: Arc<Handler> =
        Arc::new(move |method, path, body| serve_one_limited(&seg, method, path, body, &limits));
    let banner = format!("serving {}", model.display());
    serve_with(
        listen,
        config,
        Protocol {
            name: "serve-segmenter",
            route: "/v1/segment",
            banner,
        },
        handler,
    )
}

/// The command a server runs as and the route that does the work.
pub struct Protocol {
    pub name: &'static str,
    pub route: &'static str,
    /// Printed before the address (`serving models/unipart-small`).
    pub banner: String,
}

fn check_config(config: &ServeConfig) -> Result<()> {
    if config.workers == 0
        || config.max_inflight == 0
        || config.max_connections == 0
        || config.read_timeout.is_zero()
    {
        return Err(serve_err(
            "--workers, --max-inflight, --max-connections and --read-timeout-s must be positive"
                .into(),
        ));
    }
    Ok(())
}

/// Serves `handler` on `listen` (host:port; port 0 picks a free one, printed on stderr) until the
/// process ends, with `config`'s bounds.
pub fn serve_with(
    listen: &str,
    config: &ServeConfig,
    protocol: Protocol,
    handler: Arc<Handler>,
) -> Result<()> {
    check_config(config)?;
    let listener = std::net::TcpListener::bind(listen)
        .and_then(|l| l.set_nonblocking(true).map(|()| l))
        .map_err(|e| serve_err(format!("cannot listen on {listen}: {e}")))?;
    let addr = listener
        .local_addr()
        .map_err(|e| serve_err(format!("cannot read the bound address: {e}")))?;
    let state = Arc::new(State {
        handler,
        route: protocol.route,
        name: protocol.name,
        max_body_bytes: config.limits.max_body_bytes,
        slots: Arc::new(Semaphore::new(config.max_inflight)),
        workers: Arc::new(Semaphore::new(config.workers)),
        read_timeout: config.read_timeout,
    });
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .max_blocking_threads(config.workers)
        .enable_io()
        .enable_time()
        .build()
        .map_err(|e| serve_err(format!("cannot start the I/O runtime: {e}")))?;
    eprintln!("{} on http://{addr}{}", protocol.banner, protocol.route);
    runtime.block_on(accept_loop(listener, state, config.clone()))
}

/// Loads the text encoder before the first request: installs it first with `install`, else only if it
/// is in the cache (a server never installs while serving).
fn prepare_encoder(seg: &NativeSegmenter, install: bool) -> Result<()> {
    if install {
        crate::stage::segment::text::MiniLm::load_or_install()?;
    }
    if let Err(e) = seg.prompts().load_encoder() {
        if install {
            return Err(e);
        }
        eprintln!("serve-segmenter: prompts without a stored embedding will be answered 422: {e}");
    }
    Ok(())
}

async fn accept_loop(
    listener: std::net::TcpListener,
    state: Arc<State>,
    config: ServeConfig,
) -> Result<()> {
    let listener = tokio::net::TcpListener::from_std(listener)
        .map_err(|e| serve_err(format!("cannot use the listening socket: {e}")))?;
    let connections = Arc::new(Semaphore::new(config.max_connections));
    loop {
        let stream = match listener.accept().await {
            Ok((stream, _)) => stream,
            Err(e) => {
                // Out of file descriptors and the like: the listener itself is fine; wait a little.
                eprintln!("{}: accept failed: {e}", state.name);
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(permit) = Arc::clone(&connections).try_acquire_owned() else {
            drop(stream);
            continue;
        };
        let state = Arc::clone(&state);
        let timeout = config.read_timeout;
        tokio::spawn(async move {
            let service = hyper::service::service_fn(move |req| handle(req, Arc::clone(&state)));
            let connection = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(timeout)
                .serve_connection(TokioIo::new(stream), service);
            // A client that goes away or sends garbage ends only its own connection.
            let _ = connection.await;
            drop(permit);
        });
    }
}

/// A JSON answer.
fn answer(status: u16, body: String) -> Response<Full<Bytes>> {
    let mut response = Response::new(Full::new(Bytes::from(body)));
    *response.status_mut() =
        StatusCode::from_u16(status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
    response
        .headers_mut()
        .insert(CONTENT_TYPE, HeaderValue::from_static("application/json"));
    response
}

fn error(status: u16, message: String) -> Response<Full<Bytes>> {
    answer(status, serde_json::json!({ "error": message }).to_string())
}

/// An error after which the connection is closed (its body was not read).
fn error_closing(status: u16, message: String) -> Response<Full<Bytes>> {
    let mut response = error(status, message);
    response
        .headers_mut()
        .insert(CONNECTION, HeaderValue::from_static("close"));
    response
}

async fn handle(
    req: Request<Incoming>,
    state: Arc<State>,
) -> std::result::Result<Response<Full<Bytes>>, Infallible> {
    let method = req.method().as_str().to_owned();
    let path = req.uri().path().to_owned();
    if (method.as_str(), path.as_str()) != ("POST", state.route) {
        // Health and unknown routes read no body and run no model: answered here, at once.
        let (status, body) = (state.handler)(&method, &path, &mut std::io::empty());
        return Ok(answer(status, body));
    }
    Ok(work(req, &state).await)
}

async fn work(req: Request<Incoming>, state: &State) -> Response<Full<Bytes>> {
    let max = state.max_body_bytes;
    let name = state.name;
    let announced = req
        .headers()
        .get(CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if announced.is_some_and(|n| n > max) {
        return error_closing(
            413,
            format!("the body is over {max} bytes ({name} --max-body-mb)"),
        );
    }
    let Ok(slot) = Arc::clone(&state.slots).try_acquire_owned() else {
        let mut busy = error_closing(
            503,
            "--max-inflight requests are already being served".into(),
        );
        busy.headers_mut()
            .insert(RETRY_AFTER, HeaderValue::from_static("1"));
        return busy;
    };
    let limit = usize::try_from(max).unwrap_or(usize::MAX);
    let body = match tokio::time::timeout(
        state.read_timeout,
        Limited::new(req.into_body(), limit).collect(),
    )
    .await
    {
        Err(_) => {
            return error_closing(
                408,
                format!(
                    "the body did not arrive within {} s ({name} --read-timeout-s)",
                    state.read_timeout.as_secs_f64()
                ),
            )
        }
        Ok(Err(e)) if e.is::<http_body_util::LengthLimitError>() => {
            return error_closing(
                413,
                format!("the body is over {max} bytes ({name} --max-body-mb)"),
            )
        }
        Ok(Err(e)) => return error_closing(400, format!("cannot read the body: {e}")),
        Ok(Ok(collected)) => collected.to_bytes(),
    };
    let Ok(worker) = Arc::clone(&state.workers).acquire_owned().await else {
        return error_closing(503, "the server is shutting down".into());
    };
    let handler = Arc::clone(&state.handler);
    let route = state.route;
    let run = tokio::task::spawn_blocking(move || {
        let _held = (slot, worker);
        handler("POST", route, &mut &body[..])
    })
    .await;
    match run {
        Ok((status, body)) => answer(status, body),
        Err(e) => error(500, format!("the request failed: {e}")),
    }
}
