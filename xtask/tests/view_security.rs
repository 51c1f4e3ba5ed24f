//! `cargo xtask view`: nothing outside the run is served, whatever the spelling of the path;
//! only GET and HEAD; malformed requests get a 4xx and the server goes on; a flood from many
//! threads is answered in full; a folder without a run is an error.

mod view_support;

use std::process::{Command, Stdio};

use std::net::SocketAddr;
use std::path::Path;

use view_support::{Reaped, XTASK, fit, get, raw, request, serve, tmp};

/// A secret outside the run, and links to it from inside the run.
const SECRET: &str = "SECRET-OUTSIDE-THE-RUN-7f3a";

/// A demo run in `dir/out` with links out of it to `dir/secret.txt`, served.
fn served_run_with_links(dir: &Path) -> (Reaped, SocketAddr) {
    let out = dir.join("out");
    fit(&out, "params,landmarks,meshes-glb", None);
    std::fs::write(dir.join("secret.txt"), SECRET).unwrap();
    let generation = std::fs::read_link(out.join("current")).unwrap();
    let gen_dir = out.join(generation);
    std::os::unix::fs::symlink(dir.join("secret.txt"), gen_dir.join("meshes/leak.glb")).unwrap();
    std::os::unix::fs::symlink(dir, gen_dir.join("up")).unwrap();
    std::os::unix::fs::symlink(dir.join("secret.txt"), out.join("leak.json")).unwrap();
    serve(&out, &[])
}

#[test]
fn no_spelling_of_a_path_reaches_outside_the_run() {
    let dir = tmp();
    let (_server, addr) = served_run_with_links(dir.path());
    let secret = dir.path().join("secret.txt");
    let targets = [
        "/files/../secret.txt",
        "/files/..%2fsecret.txt",
        "/files/%2e%2e/secret.txt",
        "/files/%2E%2E%2Fsecret.txt",
        "/files/.%2e/secret.txt",
        "/files/%2e./secret.txt",
        "/files/%252e%252e/secret.txt",
        "/files/%c0%ae%c0%ae/secret.txt",
        "/files/..%5csecret.txt",
        "/files/..\\secret.txt",
        "/files/meshes/../../secret.txt",
        "/files/meshes/%2e%2e/%2e%2e/secret.txt",
        "/files//etc/passwd",
        "/files/%2fetc%2fpasswd",
        &format!("/files/{}", secret.display()),
        &format!("/files/%2f{}", secret.display()),
        "/files/secret.txt%00.csv",
        "/files/params.csv%00",
        "/files/meshes/leak.glb",
        "/files/up/secret.txt",
        "/files/up",
        "/files/leak.json",
        "/files/.cafm.lock",
        "/files/current/params.csv",
        "/../secret.txt",
        "/%2e%2e/secret.txt",
        "/assets/../../secret.txt",
        "/assets/%2e%2e/%2e%2e/secret.txt",
        "/row/..%2f..%2fsecret.txt",
        "/thumb/../secret.txt",
        "//etc/passwd",
    ];
    for target in targets {
        let r = get(addr, target);
        assert!(
            (400..500).contains(&r.status),
            "{target}: status {} (want a 4xx)",
            r.status
        );
        let body = String::from_utf8_lossy(&r.body);
        assert!(
            !body.contains(SECRET) && !body.contains("root:"),
            "{target} leaked: {body}"
        );
    }
    // The absolute form of the request target, with traversal in the authority's path.
    let abs = format!(
        "GET http://{addr}/files/../secret.txt HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    );
    if let Some(r) = raw(addr, abs.as_bytes()) {
        assert!(!String::from_utf8_lossy(&r.body).contains(SECRET));
    }
    // The run's own files are served, and its folders listed, without the dot names.
    assert_eq!(get(addr, "/files/params.csv").status, 200);
    let listing = get(addr, "/files/");
    assert_eq!(listing.status, 200);
    let listing = String::from_utf8_lossy(&listing.body).into_owned();
    assert!(
        listing.contains("params.csv") && !listing.contains(".cafm"),
        "{listing}"
    );
    assert_eq!(get(addr, "/files/meshes/").status, 200);
}

#[test]
fn only_get_and_head_and_malformed_requests_get_a_4xx() {
    let dir = tmp();
    let out = dir.path().join("out");
    fit(&out, "params", None);
    let (_server, addr) = serve(&out, &[]);
    for method in [
        "POST", "PUT", "DELETE", "PATCH", "OPTIONS", "TRACE", "CONNECT", "BREW",
    ] {
        let r = request(addr, method, "/files/params.csv");
        assert_eq!(r.status, 405, "{method}");
        assert_eq!(r.header("allow"), Some("GET, HEAD"), "{method}");
    }
    let head = request(addr, "HEAD", "/files/params.csv");
    let full = get(addr, "/files/params.csv");
    assert_eq!((head.status, full.status), (200, 200));
    assert!(head.body.is_empty());
    assert_eq!(
        head.header("content-length"),
        Some(full.body.len().to_string().as_str())
    );
    for junk in [
        &b"\x00\x01\x02garbage\r\n\r\n"[..],
        b"GET\r\n\r\n",
        b"GET / HTTP/9.9\r\n\r\n",
        b"GET /api/rows?limit=x HTTP/1.1\r\nConnection: close\r\n\r\n",
        b"GET /api/rows?sort=nonsense HTTP/1.1\r\nConnection: close\r\n\r\n",
        b"GET /api/rows?filter=odd HTTP/1.1\r\nConnection: close\r\n\r\n",
        b"GET /api/row HTTP/1.1\r\nConnection: close\r\n\r\n",
        b"GET /row/%ff%fe HTTP/1.1\r\nConnection: close\r\n\r\n",
        b"GET /thumb/x HTTP/1.1\r\nConnection: close\r\n\r\n",
        b"GET /api/rows?q=%ff HTTP/1.1\r\nConnection: close\r\n\r\n",
    ] {
        if let Some(r) = raw(addr, junk) {
            assert!(
                (400..500).contains(&r.status) || r.status == 505,
                "{junk:?}: {}",
                r.status
            );
        }
    }
    // A client that sends half a request and leaves does not stop the server.
    {
        use std::io::Write;
        let mut s = std::net::TcpStream::connect(addr).unwrap();
        s.write_all(b"GET /api/summ").unwrap();
    }
    let summary = get(addr, "/api/summary");
    assert_eq!(summary.status, 200);
    assert_eq!(summary.json()["rows"], 100);
}

#[test]
fn a_flood_from_many_threads_is_answered_in_full() {
    let dir = tmp();
    let (_server, addr) = served_run_with_links(dir.path());
    let targets = [
        "/",
        "/api/summary",
        "/api/rows?offset=10&limit=20&sort=-rmse",
        "/api/rows?sort=name&q=demo_01",
        "/files/params.csv",
        "/files/meshes/demo_003.glb",
        "/assets/three/three.core.js",
        "/files/meshes/leak.glb",
        "/files/..%2fsecret.txt",
    ];
    let threads: Vec<_> = (0..32)
        .map(|t| {
            std::thread::spawn(move || {
                let mut answered = 0;
                for i in 0..20 {
                    let target = targets[(t + i) % targets.len()];
                    let r = get(addr, target);
                    let leaked = String::from_utf8_lossy(&r.body).contains(SECRET);
                    assert!(!leaked, "{target} leaked");
                    let want = if target.contains("leak") || target.contains("..") {
                        404
                    } else {
                        200
                    };
                    let want = if target.contains("..") { 400 } else { want };
                    assert_eq!(r.status, want, "{target}");
                    answered += 1;
                }
                answered
            })
        })
        .collect();
    let answered: usize = threads.into_iter().map(|t| t.join().unwrap()).sum();
    assert_eq!(answered, 32 * 20);
}

/// Connections opened together and kept alive, as a browser opens six at once for a grid of
/// thumbnails: every one is answered, twice, within seconds. (tiny_http 0.12 lost the new
/// connection when one arrived while its idle threads were being woken, and a kept-alive
/// connection held its thread for good: about one burst in three left a request unanswered.)
#[test]
fn bursts_of_kept_alive_connections_are_each_answered() {
    use std::io::{BufReader, Write};
    let dir = tmp();
    let (_server, addr, _) = view_support::fit_and_serve(dir.path(), "params");
    let req = format!("GET /api/rows?limit=2 HTTP/1.1\r\nHost: {addr}\r\n\r\n");
    for round in 0..40 {
        let mut conns: Vec<_> = (0..12)
            .map(|_| std::net::TcpStream::connect(addr).unwrap())
            .collect();
        for s in &mut conns {
            s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
                .unwrap();
            s.write_all(req.as_bytes()).unwrap();
        }
        let mut readers: Vec<_> = conns.into_iter().map(BufReader::new).collect();
        for again in 0..2 {
            for (i, r) in readers.iter_mut().enumerate() {
                let got = view_support::read_response(r);
                let status = got.as_ref().map(|g| g.status);
                assert_eq!(
                    status,
                    Some(200),
                    "round {round}, connection {i}, request {again}"
                );
                if again == 0 {
                    r.get_mut().write_all(req.as_bytes()).unwrap();
                }
            }
        }
    }
}

/// A link inside the run swapped between a file of the run and the secret outside it, as
/// fast as a thread can, while it is asked for: never a byte of the secret.
#[test]
fn a_link_swapped_while_it_is_served_never_leaks() {
    let dir = tmp();
    let (_server, addr) = served_run_with_links(dir.path());
    let gen_dir = std::fs::canonicalize(dir.path().join("out/current")).unwrap();
    let link = gen_dir.join("swap.csv");
    let (inside, outside) = (gen_dir.join("params.csv"), dir.path().join("secret.txt"));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let swapper = {
        let (link, stop) = (link.clone(), stop.clone());
        std::thread::spawn(move || {
            let tmp_link = link.with_extension("tmp");
            let mut flips = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let target = if flips.is_multiple_of(2) {
                    &outside
                } else {
                    &inside
                };
                let _ = std::fs::remove_file(&tmp_link);
                std::os::unix::fs::symlink(target, &tmp_link).unwrap();
                std::fs::rename(&tmp_link, &link).unwrap();
                flips += 1;
            }
            flips
        })
    };
    let (mut served, mut refused) = (0, 0);
    for _ in 0..400 {
        let r = get(addr, "/files/swap.csv");
        assert!(!String::from_utf8_lossy(&r.body).contains(SECRET), "leaked");
        match r.status {
            200 => served += 1,
            404 => refused += 1,
            s => panic!("status {s}"),
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let flips = swapper.join().unwrap();
    assert!(
        flips > 100 && served > 0 && refused > 0,
        "{flips} flips, {served} served, {refused} refused"
    );
}

/// DNS rebinding: a loopback viewer answers its own names with the port and refuses any
/// other `Host`; one on `0.0.0.0` answers any.
#[test]
fn requests_for_another_host_are_refused() {
    let dir = tmp();
    let (_server, addr, out) = view_support::fit_and_serve(dir.path(), "params");
    let port = addr.port();
    let ask = |host: Option<&str>| {
        let host = host.map_or(String::new(), |h| format!("Host: {h}\r\n"));
        let req = format!("GET /api/summary HTTP/1.1\r\n{host}Connection: close\r\n\r\n");
        raw(addr, req.as_bytes()).unwrap()
    };
    for ok in [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("LocalHost:{port}"),
        format!("[::1]:{port}"),
    ] {
        let r = ask(Some(&ok));
        assert_eq!(r.status, 200, "{ok}");
        assert_eq!(r.json()["rows"], 100);
    }
    for bad in [
        format!("evil.example:{port}"),
        format!("127.0.0.1.evil.example:{port}"),
        "127.0.0.1".to_string(),
        format!("localhost:{}", port.wrapping_add(1)),
    ] {
        let r = ask(Some(&bad));
        assert_eq!(r.status, 403, "{bad}");
        assert!(
            !String::from_utf8_lossy(&r.body).contains("\"rows\""),
            "{bad}"
        );
    }
    assert_eq!(ask(None).status, 400);
    let (_public, public) = serve(&out, &["--host", "0.0.0.0"]);
    let req = format!(
        "GET /api/summary HTTP/1.1\r\nHost: cat-box.local:{}\r\nConnection: close\r\n\r\n",
        public.port()
    );
    assert_eq!(raw(public, req.as_bytes()).unwrap().status, 200);
}

#[test]
fn a_folder_without_a_run_is_a_clear_error_and_a_public_host_a_warning() {
    let dir = tmp();
    for (out, want) in [
        (dir.path().join("missing"), "no such folder"),
        (dir.path().to_path_buf(), "no fitted run"),
    ] {
        let o = Command::new(XTASK)
            .arg("view")
            .arg(&out)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{err}");
        assert!(o.stdout.is_empty());
    }
    let out = dir.path().join("out");
    fit(&out, "params", None);
    let (mut server, addr) = serve(&out, &["--host", "0.0.0.0"]);
    assert_eq!(addr.ip().to_string(), "127.0.0.1");
    assert_eq!(get(addr, "/api/summary").status, 200);
    // Ctrl-C: a clean stop, status 0, after the warning.
    let pid = server.0.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    let status = server.0.wait().unwrap();
    let mut err = String::new();
    std::io::Read::read_to_string(&mut server.0.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(err.contains("warning: listening on 0.0.0.0"), "{err}");
    assert!(err.contains("stopped"), "{err}");
}
