//! `recd fe`'s flags.

use super::JsonArg;
use clap::Args;
use std::path::PathBuf;

/// `recd fe`.
#[derive(Debug, Args)]
pub struct FeArgs {
    /// The output folder: the tables, `fe-summary.json`, and the solvers' files in `work/`.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Mesh level: coarse (0.8 mm elements in the machine, about 80 s on 2 cores), medium
    /// (0.4 mm) or fine (0.2 mm, for results).
    #[arg(long, default_value = "coarse")]
    pub mesh: recd_fe::damper::MeshLevel,
    /// A geometry file instead of the shipped one (host/fe/data/rec-damper.toml has every key).
    #[arg(long, value_name = "FILE.toml")]
    pub geometry: Option<PathBuf>,
    /// Piston positions over the electrical period (two pitches) for the flux linkage.
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u16).range(8..=360))]
    pub positions: u16,
    /// Solves at once (default: the machine's cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    pub jobs: Option<u16>,
    /// `--json`.
    #[command(flatten)]
    pub output: JsonArg,
}

impl FeArgs {
    /// The FE run these flags ask for.
    pub fn spec(&self) -> recd_fe::run::FeSpec {
        recd_fe::run::FeSpec {
            mesh: self.mesh,
            geometry: self.geometry.clone(),
            positions: usize::from(self.positions),
            jobs: self.jobs.map(usize::from),
            quiet: self.output.json,
            ..recd_fe::run::FeSpec::new(self.out.clone())
        }
    }
}
