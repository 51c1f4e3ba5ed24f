//! Writes a few generated heads as OBJ for a quick look:
//! `cargo run -p cafm-synth --example heads_obj -- OUT_DIR [COUNT] [SEED]`
//! (`OUT_DIR 50 2008` gives the demo model's training meshes).

use std::fmt::Write as _;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(
        args.next()
            .ok_or("usage: heads_obj OUT_DIR [COUNT] [SEED]")?,
    );
    let count: usize = args.next().map_or(Ok(4), |s| s.parse())?;
    let seed: u64 = args.next().map_or(Ok(1), |s| s.parse())?;
    std::fs::create_dir_all(&out)?;
    // The same heads, names and order as cafm-learn's demo set for the same seed.
    for (i, mesh) in cafm_synth::heads(seed, count).iter().enumerate() {
        let mut text = String::new();
        for p in &mesh.positions {
            writeln!(text, "v {} {} {}", p[0], p[1], p[2])?;
        }
        for t in &mesh.triangles {
            writeln!(text, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
        }
        std::fs::write(out.join(format!("head_{i:02}.obj")), text)?;
    }
    Ok(())
}
