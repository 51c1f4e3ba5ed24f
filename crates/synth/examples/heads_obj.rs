//! Writes a few generated heads as OBJ for a quick look:
//! `cargo run -p cafm-synth --example heads_obj -- OUT_DIR [COUNT] [SEED]`
//! (`OUT_DIR 50 2008` gives the demo model's training meshes).

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(
        args.next()
            .ok_or("usage: heads_obj OUT_DIR [COUNT] [SEED]")?,
    );
    let count: usize = args.next().map_or(Ok(4), |s| s.parse())?;
    let seed: u64 = args.next().map_or(Ok(1), |s| s.parse())?;
    std::fs::create_dir_all(&out)?;
    // The same heads, names and order as cafm-demo's training set for the same seed.
    for (i, mesh) in cafm_synth::heads(seed, count).iter().enumerate() {
        cafm_mesh::write_obj(&out.join(format!("head_{i:02}.obj")), mesh)?;
    }
    Ok(())
}
