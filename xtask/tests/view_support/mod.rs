//! Shared by the `view_*` tests: a demo run fitted by the built binary, `xtask view` started
//! on it, and raw HTTP/1.1 over a socket (so malformed requests can be sent too).

#![allow(dead_code, reason = "each test file uses part of the support")]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

pub const XTASK: &str = env!("CARGO_BIN_EXE_xtask");

/// A fresh folder, removed when dropped.
pub fn tmp() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("cafm-view-")
        .tempdir()
        .unwrap()
}

/// A child process killed and reaped when dropped.
pub struct Reaped(pub Child);

impl Drop for Reaped {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// Fits the demo model to `landmarks` (the demo's own when `None`) into `out`.
pub fn fit(out: &Path, outputs: &str, landmarks: Option<&Path>) {
    let mut cmd = Command::new(XTASK);
    cmd.args(["fit-dataset", "--out"])
        .arg(out)
        .args(["--outputs", outputs]);
    if let Some(l) = landmarks {
        cmd.arg("--model")
            .arg(repo().join("fixtures/demo/model.cafm"))
            .arg("--landmarks")
            .arg(l);
    }
    let o = cmd.stdin(Stdio::null()).output().unwrap();
    assert!(
        o.status.success(),
        "fit-dataset: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// The first `n` rows of the demo landmarks, as a CSV in `dir`.
pub fn demo_subset(dir: &Path, n: usize) -> PathBuf {
    let text = std::fs::read_to_string(repo().join("fixtures/demo/landmarks.csv")).unwrap();
    let lines: Vec<&str> = text.lines().take(n + 1).collect();
    let p = dir.join(format!("first{n}.csv"));
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

/// `xtask view OUT` on a free port: the child and the address from its first line.
pub fn serve(out: &Path, extra: &[&str]) -> (Reaped, SocketAddr) {
    let mut child = Command::new(XTASK)
        .arg("view")
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("http://")
        .and_then(|s| s.strip_suffix('/'))
        .unwrap_or_else(|| panic!("first line is the URL, got {line:?}"))
        .parse()
        .unwrap();
    (Reaped(child), addr)
}

/// The demo run with `outputs` fitted into `dir/out` and served: the server, its address
/// and the run folder.
pub fn fit_and_serve(dir: &Path, outputs: &str) -> (Reaped, SocketAddr, PathBuf) {
    let out = dir.join("out");
    fit(&out, outputs, None);
    let (server, addr) = serve(&out, &[]);
    (server, addr, out)
}

/// `GET target`, which must answer 200 with `content_type`.
pub fn get_ok(addr: SocketAddr, target: &str, content_type: &str) -> Response {
    let r = get(addr, target);
    assert_eq!(
        (r.status, r.header("content-type")),
        (200, Some(content_type)),
        "{target}"
    );
    r
}

/// A response: status, headers (lower-case names) and body.
#[derive(Debug)]
pub struct Response {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Response {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_str())
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            let text = String::from_utf8_lossy(&self.body);
            panic!(
                "not JSON ({e}): {}",
                text.chars().take(300).collect::<String>()
            )
        })
    }
}

/// Sends `raw` bytes and reads the whole answer (the server closes after `Connection:
/// close`). `None` when the server closed without a status line.
pub fn raw(addr: SocketAddr, request: &[u8]) -> Option<Response> {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    s.write_all(request).unwrap();
    let mut bytes = Vec::new();
    let _ = s.read_to_end(&mut bytes);
    let end = bytes.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = String::from_utf8_lossy(&bytes[..end]).into_owned();
    let mut lines = head.split("\r\n");
    let status = lines.next()?.split(' ').nth(1)?.parse().ok()?;
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(n, v)| (n.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    Some(Response {
        status,
        headers,
        body: bytes[end + 4..].to_vec(),
    })
}

/// `METHOD target` as a well-formed request.
pub fn request(addr: SocketAddr, method: &str, target: &str) -> Response {
    let req = format!("{method} {target} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    raw(addr, req.as_bytes()).unwrap_or_else(|| panic!("{method} {target}: no answer"))
}

/// `GET target`.
pub fn get(addr: SocketAddr, target: &str) -> Response {
    request(addr, "GET", target)
}

/// Reads one response from a kept-alive connection: the head, then `Content-Length` bytes.
/// `None` when the connection closed or timed out before a whole response came.
pub fn read_response(s: &mut BufReader<TcpStream>) -> Option<Response> {
    let mut head = Vec::new();
    while !head.ends_with(b"\r\n\r\n") {
        let n = s.read_until(b'\n', &mut head).ok()?;
        if n == 0 {
            return None;
        }
    }
    let head = String::from_utf8_lossy(&head).into_owned();
    let mut lines = head.trim_end().split("\r\n");
    let status = lines.next()?.split(' ').nth(1)?.parse().ok()?;
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(n, v)| (n.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let len: usize = headers
        .iter()
        .find(|(n, _)| n == "content-length")
        .and_then(|(_, v)| v.parse().ok())?;
    let mut body = vec![0; len];
    s.read_exact(&mut body).ok()?;
    Some(Response {
        status,
        headers,
        body,
    })
}
