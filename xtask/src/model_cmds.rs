//! (stub) build-model, model-report, export-gltf.
use std::process::ExitCode;

/// Arguments of build-model.
#[derive(clap::Args)]
pub struct BuildArgs {}
/// Arguments of model-report.
#[derive(clap::Args)]
pub struct ReportArgs {}
/// Arguments of export-gltf.
#[derive(clap::Args)]
pub struct ExportArgs {}

/// build-model.
pub fn build(_args: BuildArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not implemented yet")
}
/// model-report.
pub fn report(_args: ReportArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not implemented yet")
}
/// export-gltf.
pub fn export(_args: ExportArgs) -> anyhow::Result<ExitCode> {
    anyhow::bail!("not implemented yet")
}
