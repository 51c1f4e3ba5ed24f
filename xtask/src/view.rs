//! `cargo xtask view OUT`: serves a fitted run to the browser (`cafm-view`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

use crate::ui::{errln, outln};

/// Arguments of `cargo xtask view`.
#[derive(Parser)]
#[command(
    after_help = "Prints the URL (http://127.0.0.1:PORT/) on its first line, then serves \
until Ctrl-C. Pages: / (every row: sort, filter, search), /row/IMAGE (overlay, mesh in 3D, \
camera, landmarks, files); JSON: /api/summary, /api/rows?offset=&limit=&sort=&filter=&q=, \
/api/row?image=KEY; the run's files under /files/. Exit status 1 when OUT holds no run."
)]
pub struct Args {
    /// The run folder (fit-dataset's --out).
    #[arg(value_name = "OUT")]
    out: PathBuf,
    /// Port to listen on; 0 picks a free one.
    #[arg(long, default_value_t = 0, value_name = "N")]
    port: u16,
    /// Address to listen on; anything but a loopback address shows the run to the network.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    host: String,
}

/// Serves `args.out` until Ctrl-C (exit 0).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let viewer = cafm::view::Viewer::bind(&args.out, &args.host, args.port)?;
    let stopper = viewer.stopper();
    ctrlc::set_handler(move || stopper.stop())?;
    outln!("{}", viewer.url())?;
    if viewer.is_public() {
        errln!(
            "warning: listening on {}: anyone who can reach this machine can read the run in {}",
            args.host,
            args.out.display()
        )?;
    }
    viewer.serve()?;
    // The URL was the work's output; a closed stderr now loses nothing.
    let _ = errln!("stopped");
    Ok(ExitCode::SUCCESS)
}
