//! The JSON-over-HTTP client both remote protocols use (segmenters, grasp generators): one POST with a
//! time limit and a bounded answer, retried with a doubling back-off while the fault can pass
//! (connection refused, timeouts, HTTP 5xx), every failure classified as a [`RemoteFault`].

use std::time::Duration;

pub use super::error::RemoteFault;

impl RemoteFault {
    pub fn as_str(&self) -> &'static str {
        match self {
            RemoteFault::ConnectionRefused => "connection_refused",
            RemoteFault::Timeout => "timeout",
            RemoteFault::Transport => "transport",
            RemoteFault::HttpStatus => "http_status",
            RemoteFault::MalformedResponse => "malformed_response",
            RemoteFault::WrongPointCount => "wrong_point_count",
            RemoteFault::InvalidScores => "invalid_scores",
            RemoteFault::InvalidGrasp => "invalid_grasp",
        }
    }

    /// Worth another attempt: the server may come up, catch up or recover.
    pub fn transient(&self, status: Option<u16>) -> bool {
        match self {
            RemoteFault::ConnectionRefused | RemoteFault::Timeout | RemoteFault::Transport => true,
            RemoteFault::HttpStatus => status.is_some_and(|s| s >= 500),
            _ => false,
        }
    }
}

/// The largest answer a client reads: a broken server sending more would otherwise take the client's
/// memory (a segmenter's 100 000 scores are ~2 MB, a generator's 64 grasps a few kB).
const MAX_ANSWER_BYTES: u64 = 64 << 20;

/// A client of one server.
pub struct JsonClient {
    url: String,
    agent: ureq::Agent,
    retries: u32,
    backoff_s: f64,
}

impl JsonClient {
    /// `url` is the server's base (`http://host:port`); each request gets `timeout_s` from connect to
    /// last byte, and `retries` extra attempts after a transient fault, the first after `backoff_s`.
    pub fn new(url: &str, timeout_s: f64, retries: u32, backoff_s: f64) -> Self {
        let agent = ureq::Agent::config_builder()
            .timeout_global(Some(Duration::from_secs_f64(timeout_s)))
            .http_status_as_error(false)
            .build()
            .into();
        JsonClient {
            url: url.trim_end_matches('/').to_string(),
            agent,
            retries,
            backoff_s,
        }
    }

    /// POSTs `body` (JSON) to `{url}{path}` and reads a 2xx answer with `parse`, retrying transient
    /// faults; the last fault and what it said (with the attempts made) otherwise.
    pub fn post<T>(
        &self,
        path: &str,
        body: &[u8],
        parse: impl Fn(&str) -> Result<T, (RemoteFault, String)>,
    ) -> Result<T, (RemoteFault, String)> {
        let mut wait = self.backoff_s;
        let mut tries = 0;
        loop {
            tries += 1;
            let outcome = self
                .attempt(path, body)
                .and_then(|text| parse(&text).map_err(|(f, m)| (f, None, m)));
            match outcome {
                Ok(v) => return Ok(v),
                Err((kind, status, msg)) => {
                    if tries > self.retries as usize || !kind.transient(status) {
                        return Err((kind, format!("{msg} (after {tries} attempt(s))")));
                    }
                }
            }
            std::thread::sleep(Duration::from_secs_f64(wait));
            wait *= 2.0;
        }
    }

    /// One attempt: the 2xx body, or the fault and (for HTTP errors) the status.
    fn attempt(
        &self,
        path: &str,
        body: &[u8],
    ) -> Result<String, (RemoteFault, Option<u16>, String)> {
        let url = format!("{}{path}", self.url);
        let mut resp = self
            .agent
            .post(&url)
            .header("content-type", "application/json")
            .send(body)
            .map_err(|e| {
                let kind = match &e {
                    ureq::Error::Timeout(_) => RemoteFault::Timeout,
                    ureq::Error::Io(io) if io.kind() == std::io::ErrorKind::ConnectionRefused => {
                        RemoteFault::ConnectionRefused
                    }
                    ureq::Error::Io(io) if io.kind() == std::io::ErrorKind::TimedOut => {
                        RemoteFault::Timeout
                    }
                    _ => RemoteFault::Transport,
                };
                (kind, None, e.to_string())
            })?;
        let status = resp.status().as_u16();
        let text = resp
            .body_mut()
            .with_config()
            .limit(MAX_ANSWER_BYTES)
            .read_to_string()
            .map_err(|e| match e {
                ureq::Error::Timeout(_) => (RemoteFault::Timeout, None, e.to_string()),
                _ => (
                    RemoteFault::Transport,
                    None,
                    format!("reading the body: {e}"),
                ),
            })?;
        if !(200..300).contains(&status) {
            let short: String = text.chars().take(300).collect();
            return Err((
                RemoteFault::HttpStatus,
                Some(status),
                format!("HTTP {status}: {short}"),
            ));
        }
        Ok(text)
    }
}
