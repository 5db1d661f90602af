//! `partgrasp serve-segmenter`: the native model behind partgrasp's HTTP segmenter protocol
//! (`docs/segmenter-protocol.md`). The protocol itself ([`crate::stage::segment::remote::serve_one`]) is
//! kept apart from the HTTP library, so it is tested without sockets; this is only the accept loop.

use std::path::Path;

use crate::base::error::{Error, Result};
use crate::stage::segment::remote::{serve_one_limited, ServeLimits};
use crate::stage::segment::unipart::NativeSegmenter;

/// Serves `model` on `listen` (host:port), one request at a time, until the process ends; a body or a
/// cloud over `limits` is answered 413.
///
/// Known limit (issue 36): tiny_http discards the unread rest of a body by allocating a buffer of its
/// announced size when the request is dropped (`EqualReader::drop`), so a `Content-Length` of 10¹²
/// still aborts the process whatever the handler answers. Closing that needs another HTTP server.
pub fn serve(model: &Path, listen: &str, limits: &ServeLimits) -> Result<()> {
    let seg = NativeSegmenter::load(model)?;
    let server = tiny_http::Server::http(listen).map_err(|e| Error::Segmenter {
        segmenter: "serve-segmenter".into(),
        message: format!("cannot listen on {listen}: {e}"),
    })?;
    let json = tiny_http::Header::from_bytes("content-type", "application/json").map_err(|()| {
        Error::Segmenter {
            segmenter: "serve-segmenter".into(),
            message: "bad content-type header".into(),
        }
    })?;
    eprintln!("serving {} on http://{listen}/v1/segment", model.display());
    for mut request in server.incoming_requests() {
        let (method, url) = (
            request.method().as_str().to_string(),
            request.url().to_string(),
        );
        let (status, body) = serve_one_limited(&seg, &method, &url, request.as_reader(), limits);
        let response = tiny_http::Response::from_string(body)
            .with_status_code(status)
            .with_header(json.clone());
        if let Err(e) = request.respond(response) {
            eprintln!("serve-segmenter: client went away: {e}");
        }
    }
    Ok(())
}
