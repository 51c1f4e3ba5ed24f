//! Time of one Gold Standard affine camera estimate (`cafm::affine::estimate`) and its
//! weak-perspective decomposition on 13 points, with and without weights:
//! `cargo run --release -p cafm-benches --example affine_timing`
//! (nanoseconds per call, wall clock and, on Linux, this thread's CPU time, which other
//! processes competing for the cores do not inflate).

use std::hint::black_box;

use cafm::affine::estimate;
use cafm::camera::{EulerAngles, Rotation, WeakPerspective};

/// Nanoseconds this thread has run on a CPU (Linux), so the timing is not inflated by other
/// processes competing for the cores; wall-clock time elsewhere.
fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}

fn main() {
    let cam = WeakPerspective {
        scale: 120.0,
        rotation: Rotation::from_angles(EulerAngles {
            pitch: 10.0,
            yaw: 25.0,
            roll: -5.0,
        }),
        translation: [300.0, 200.0],
    };
    let p3: Vec<[f64; 3]> = (0..13)
        .map(|i| {
            let t = f64::from(i);
            [(t * 0.7).sin(), (t * 1.3).cos(), (t * 0.37).sin() * 0.5]
        })
        .collect();
    let p2: Vec<[f64; 2]> = p3
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let p = cam.project(x);
            [p[0] + (i as f64 * 0.9).sin(), p[1] + (i as f64 * 2.1).cos()]
        })
        .collect();
    let w = [1.0; 13];
    let iters = 2_000_000u32;
    let measure = |f: &dyn Fn() -> f64| {
        let (wall, cpu) = (std::time::Instant::now(), cpu_ns());
        let mut acc = 0.0;
        for _ in 0..iters {
            acc += f();
        }
        black_box(acc);
        let wall = wall.elapsed().as_secs_f64() * 1e9 / f64::from(iters);
        let cpu = cpu
            .zip(cpu_ns())
            .map(|(a, b)| (b - a) as f64 / f64::from(iters));
        (wall, cpu)
    };
    for (label, weights) in [("no weights", None), ("weights", Some(&w[..]))] {
        let both = measure(&|| {
            let a = estimate(black_box(&p3), black_box(&p2), black_box(weights)).unwrap();
            a.to_weak_perspective().unwrap().scale
        });
        let est = measure(&|| {
            estimate(black_box(&p3), black_box(&p2), black_box(weights))
                .unwrap()
                .rows[0][0]
        });
        println!(
            "N = 13, {label}: estimate + to_weak_perspective {:.0} ns wall / {:.0} ns cpu; estimate {:.0} / {:.0}",
            both.0,
            both.1.unwrap_or(f64::NAN),
            est.0,
            est.1.unwrap_or(f64::NAN)
        );
    }
}
