//! `cargo xtask view` while `fit-dataset` replaces the run: every response comes from one
//! run (its `X-Cafm-Run` header, its JSON's `run` and its content agree), and the server
//! follows `current` to the new run.

mod view_support;

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use view_support::{demo_subset, fit, get, serve, tmp};

#[test]
fn responses_never_mix_two_runs_while_a_new_run_commits() {
    let dir = tmp();
    let out = dir.path().join("out");
    let half = demo_subset(dir.path(), 50);
    fit(&out, "params,landmarks", None);
    let (_server, addr) = serve(&out, &[]);
    assert_eq!(get(addr, "/api/summary").json()["rows"], 100);

    let done = Arc::new(AtomicBool::new(false));
    // run id -> rows, as each kind of response saw it.
    let seen: Arc<Mutex<HashMap<String, Vec<usize>>>> = Arc::default();
    let readers: Vec<_> = (0..4)
        .map(|t| {
            let (done, seen) = (Arc::clone(&done), Arc::clone(&seen));
            std::thread::spawn(move || {
                let mut n = 0usize;
                while !done.load(Ordering::SeqCst) || n < 20 {
                    let (run, rows) = match (t + n) % 3 {
                        0 => {
                            let r = get(addr, "/api/rows?limit=1000");
                            assert_eq!(r.status, 200);
                            let j = r.json();
                            assert_eq!(r.header("x-cafm-run"), j["run"].as_str());
                            assert_eq!(
                                j["rows"].as_array().unwrap().len(),
                                j["total"].as_u64().unwrap() as usize
                            );
                            (
                                j["run"].as_str().unwrap().to_string(),
                                j["total"].as_u64().unwrap() as usize,
                            )
                        }
                        1 => {
                            let r = get(addr, "/files/params.csv");
                            assert_eq!(r.status, 200);
                            let lines = r.body.iter().filter(|&&b| b == b'\n').count() - 1;
                            (r.header("x-cafm-run").unwrap().to_string(), lines)
                        }
                        _ => {
                            let r = get(addr, "/api/summary");
                            assert_eq!(r.status, 200);
                            let j = r.json();
                            assert_eq!(
                                j["run"], j["summary"]["run"],
                                "summary.json of the same run"
                            );
                            (
                                j["run"].as_str().unwrap().to_string(),
                                j["rows"].as_u64().unwrap() as usize,
                            )
                        }
                    };
                    seen.lock().unwrap().entry(run).or_default().push(rows);
                    n += 1;
                }
            })
        })
        .collect();
    // Runs alternate between 50 and 100 rows: run id k has 50 rows when k is even.
    for k in 2u64..=5 {
        let landmarks = k.is_multiple_of(2).then_some(half.as_path());
        fit(&out, "params,landmarks", landmarks);
    }
    done.store(true, Ordering::SeqCst);
    for r in readers {
        r.join().unwrap();
    }
    let seen = seen.lock().unwrap();
    for (run, rows) in seen.iter() {
        let k: u64 = run.parse().unwrap();
        let want = if k.is_multiple_of(2) { 50 } else { 100 };
        assert!(
            rows.iter().all(|&r| r == want),
            "run {run}: rows {rows:?}, want {want}"
        );
    }
    // After the last commit, the server shows the last run.
    let last = get(addr, "/api/summary").json();
    assert_eq!(
        (last["run"].as_str(), last["rows"].as_u64()),
        (Some("5"), Some(100))
    );
    assert!(
        seen.len() >= 2,
        "the readers saw more than one run: {:?}",
        seen.keys()
    );
}
