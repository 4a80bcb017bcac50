//! `recd report [DIR|LOG.mcap]… --out report.html`: one self-contained HTML page a person opens
//! in a browser: the verdict table of each plan folder (`recd test`'s `results.json`), time
//! series of each logged run (piston speed, R_L per phase, harvested power, the firmware state
//! with its faults, every tick around each fail-safe event, the distributions of R_L per phase,
//! load power and piston speed, and a real-time run's loop-lateness histogram), and the paper's
//! figures reproduced from this code beside the paper's values
//! ([`figures`]). Every chart is inline SVG drawn with `plotters`: no script, no font and nothing
//! else is fetched. Each figure's data goes out as CSV in `<out stem>-data/` beside the page,
//! with each chart as an SVG file of its own (`<figure>-<n>.svg`).
//!
//! A sweep folder (`recd sweep --out DIR`, with road, speed and setup axes) given as an input
//! supplies Figs. 11–12 instead of the report's own 60 s runs; an FE sweep folder (`case =
//! "fe"`, over `piston.zeta` and `piston.pole_ratio`) supplies the design curves of Fig. 7a,
//! which the report does not compute itself (each FE case takes minutes).
//!
//! Choices: a folder's `*.mcap` logs are all plotted; a time series is drawn as its min/max
//! envelope over at most 750 runs of ticks (one per pixel column, `envelope.rs`), and the 2 s
//! around the largest piston speed at every tick, and the 2 s around each of the first 8
//! fail-safe events of a run (`events.rs`); the distributions counted in constant memory
//! (`distributions.rs`: fixed R_L classes, histograms whose bins widen by doubling); an open
//! phase (R_L = ∞) is drawn at 1,000 Ω; the firmware state against its named states; legends
//! beside the plot, not on it;
//! the loop lateness of a real-time run is the histogram its summary carries
//! (`loop_lateness_histogram_us`: the log has no per-tick lateness), drawn bin by bin.

mod design;
mod detail;
mod distributions;
mod envelope;
mod events;
pub mod figures;
mod html;
mod numbers;
mod runs;

use crate::error::CampaignError;
use recd_engine::spec::ReportSpec;
use std::path::PathBuf;

/// What `recd report` wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReportSummary {
    /// The page.
    pub page: PathBuf,
    /// Its size, bytes.
    pub page_bytes: u64,
    /// The folder of CSVs.
    pub data_dir: PathBuf,
    /// Figures (paper and runs).
    pub figures: usize,
    /// Plans whose verdicts are shown.
    pub plans: usize,
    /// Logged runs plotted.
    pub runs: usize,
    /// Wall time, s.
    pub wall_time_s: f64,
}

impl std::fmt::Display for ReportSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "report {} ({} bytes): {} figures, {} plans, {} runs; data in {} ({:.1} s)",
            self.page.display(),
            self.page_bytes,
            self.figures,
            self.plans,
            self.runs,
            self.data_dir.display(),
            self.wall_time_s
        )
    }
}

/// `recd report`: what to print on stdout.
pub fn command(
    spec: &ReportSpec,
    json: bool,
) -> Result<recd_engine::render::Output, CampaignError> {
    Ok(recd_engine::runs::output(&run(spec)?, json, None))
}

/// Writes the page a report spec asks for (and its figures' data beside it): its inputs read
/// first, the paper's figures computed, then the files written.
pub fn run(spec: &ReportSpec) -> Result<ReportSummary, CampaignError> {
    let started = std::time::Instant::now();
    let inputs = runs::gather(&spec.inputs)?;
    runs::refuse_to_overwrite(&inputs, &spec.out)?;
    // The logs first: a bad one is refused before the figures take their seconds.
    let run_figures: Vec<figures::Figure> = inputs
        .logs
        .iter()
        .map(|p| runs::time_series(p))
        .collect::<Result<_, _>>()?;
    let params = recd_engine::params::RunParams::default();
    let mut paper = vec![
        figures::force_velocity(&params),
        figures::phase_voltages(&params),
        figures::damping_and_power(&params)?,
    ];
    let ride = match &inputs.sweep {
        Some(table) => runs::ride_from_sweep(table)?,
        None => figures::ride_sweep()?,
    };
    let source = inputs.sweep.as_ref().map_or_else(
        || "the mean of 2 road seeds of 60 s per point, run for this report".to_string(),
        |t| {
            format!(
                "the mean of the replicates of the sweep table {}",
                t.display()
            )
        },
    );
    paper.push(figures::comfort_and_road_holding(&ride, &source));
    paper.push(figures::piston_speed(&ride));
    paper.push(figures::body_transfer_function(&params));
    if let Some(table) = &inputs.fe_sweep {
        let points = design::design_from_sweep(table)?;
        paper.push(design::design_curves(
            &points,
            &format!("the FE sweep table {}", table.display()),
        )?);
    }
    let stem = spec
        .out
        .file_stem()
        .map_or_else(|| "report".into(), |s| s.to_string_lossy().into_owned());
    let data_dir = spec.out.with_file_name(format!("{stem}-data"));
    std::fs::create_dir_all(&data_dir).map_err(|source| CampaignError::Io {
        path: data_dir.clone(),
        source,
    })?;
    for f in paper.iter().chain(&run_figures) {
        let path = data_dir.join(format!("{}.csv", f.id));
        recd_engine::files::write_atomically(&path, f.csv().as_bytes())?;
        // Each chart on its own too, for slides and documents (docs/campaigns.md's figure is one).
        for (k, c) in f.charts.iter().enumerate() {
            let path = data_dir.join(format!("{}-{}.svg", f.id, k + 1));
            recd_engine::files::write_atomically(&path, html::svg(c)?.as_bytes())?;
        }
    }
    let page = html::page(&html::Page {
        plans: &inputs.plans,
        runs: &run_figures,
        paper: &paper,
        data_dir_name: &format!("{stem}-data"),
    })?;
    recd_engine::files::write_atomically(&spec.out, page.as_bytes())?;
    Ok(ReportSummary {
        page: spec.out.clone(),
        page_bytes: page.len() as u64,
        data_dir,
        figures: paper.len() + run_figures.len(),
        plans: inputs.plans.len(),
        runs: run_figures.len(),
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
