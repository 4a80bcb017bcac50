//! Fig. 7a from an FE sweep's table (`recd sweep` with `case = "fe"`): the short-circuit damping
//! against ζ and against the iron-pole height / pitch, each curve normalised by its maximum,
//! beside the paper's optima. The report does not run the FE itself (each case takes minutes):
//! an FE sweep folder given as an input supplies the figure.

use super::figures::{line, Chart, Figure, Series, Style};
use crate::error::CampaignError;
use recd_engine::error::HostError;
use std::path::Path;

fn bad(path: &Path, why: &str) -> HostError {
    HostError::BadValue {
        option: "DIR|LOG.mcap",
        why: format!("{}: {why}", path.display()),
    }
}

/// The column that marks an FE sweep's table.
const FE_MARK: &str = "short_circuit_damping_ns_per_m";

/// Whether a sweep table is an FE sweep's (its header has the FE result columns).
pub(super) fn is_fe_table(path: &Path) -> Result<bool, CampaignError> {
    let mut r = csv::Reader::from_path(path).map_err(|e| bad(path, &e.to_string()))?;
    let header = r.headers().map_err(|e| bad(path, &e.to_string()))?;
    Ok(header.iter().any(|h| h == FE_MARK))
}

/// One FE case of a design sweep: the geometry's ζ and pole ratio, and its damping at short
/// and open circuit (N·s/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignPoint {
    /// Pitch / piston length.
    pub zeta: f64,
    /// Iron-pole height / pitch.
    pub pole_ratio: f64,
    /// Short-circuit damping.
    pub short_ns_per_m: f64,
    /// Open-circuit damping (the iron's eddy currents alone).
    pub open_ns_per_m: f64,
}

/// Fig. 7a's points from an FE sweep's table (`case = "fe"`); rows whose case failed are left
/// out.
pub fn design_from_sweep(path: &Path) -> Result<Vec<DesignPoint>, CampaignError> {
    let (mut r, cols) = super::runs::sweep_table(
        path,
        [
            "zeta",
            "pole_ratio",
            FE_MARK,
            "open_circuit_damping_ns_per_m",
            "error",
        ],
        "an FE sweep's table has it",
    )?;
    let mut points = Vec::new();
    for (i, row) in r.records().enumerate() {
        let row = row.map_err(|e| bad(path, &e.to_string()))?;
        if !row.get(cols[4]).unwrap_or_default().is_empty() {
            continue;
        }
        let num = |k: usize| -> Result<f64, CampaignError> {
            let cell = row.get(cols[k]).unwrap_or_default();
            Ok(cell
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(path, &format!("row {}: `{cell}` is not a number", i + 2)))?)
        };
        points.push(DesignPoint {
            zeta: num(0)?,
            pole_ratio: num(1)?,
            short_ns_per_m: num(2)?,
            open_ns_per_m: num(3)?,
        });
    }
    if points.is_empty() {
        return Err(CampaignError::from(bad(
            path,
            "no case of the FE sweep ran",
        )));
    }
    Ok(points)
}

/// The paper's optimum of ζ (Fig. 7a).
pub const PAPER_BEST_ZETA: f64 = 0.18;
/// The paper's optimum of the iron-pole height / pitch, and its ref. [24]'s range.
pub const PAPER_BEST_POLE_RATIO: (f64, [f64; 2]) = (0.27, [0.21, 0.29]);

/// One design curve: the points that vary `x` with the other ratio held, per held value.
fn design_series(
    points: &[DesignPoint],
    x: fn(&DesignPoint) -> f64,
    held: fn(&DesignPoint) -> f64,
    held_name: &str,
) -> (Vec<Series>, Vec<(f64, f64, f64)>) {
    let mut groups: std::collections::BTreeMap<u64, Vec<&DesignPoint>> = Default::default();
    for p in points {
        groups.entry(held(p).to_bits()).or_default().push(p);
    }
    let (mut series, mut maxima) = (Vec::new(), Vec::new());
    for (h, mut g) in groups {
        g.sort_by(|a, b| x(a).total_cmp(&x(b)));
        g.dedup_by(|a, b| x(a) == x(b));
        if g.len() < 2 {
            continue;
        }
        let h = f64::from_bits(h);
        let best = g
            .iter()
            .copied()
            .max_by(|a, b| a.short_ns_per_m.total_cmp(&b.short_ns_per_m))
            .map_or(0.0, |p| p.short_ns_per_m);
        let best_em = g
            .iter()
            .map(|p| p.short_ns_per_m - p.open_ns_per_m)
            .fold(f64::MIN, f64::max);
        if let Some(p) = g.iter().find(|p| p.short_ns_per_m == best) {
            maxima.push((h, x(p), best));
        }
        series.push(line(
            &format!("short circuit, {held_name} {h}"),
            g.iter().map(|p| (x(p), p.short_ns_per_m / best)).collect(),
        ));
        series.push(line(
            &format!("short − open, {held_name} {h}"),
            g.iter()
                .map(|p| (x(p), (p.short_ns_per_m - p.open_ns_per_m) / best_em))
                .collect(),
        ));
    }
    (series, maxima)
}

/// Fig. 7a: the short-circuit damping (10 Hz, quarter-pitch amplitude), normalised by each
/// curve's maximum, against ζ and against the iron-pole height / pitch, from an FE sweep's
/// rows, beside the paper's optima. A curve needs two values of its ratio with the other held.
pub fn design_curves(points: &[DesignPoint], source: &str) -> Result<Figure, CampaignError> {
    let marker = |name: &str, pts: Vec<(f64, f64)>| Series {
        name: name.into(),
        points: pts,
        style: Style::Points,
    };
    let (mut by_zeta, zeta_max) = design_series(points, |p| p.zeta, |p| p.pole_ratio, "pole");
    let (mut by_pole, pole_max) = design_series(points, |p| p.pole_ratio, |p| p.zeta, "ζ");
    if by_zeta.is_empty() && by_pole.is_empty() {
        return Err(CampaignError::from(HostError::BadValue {
            option: "DIR|LOG.mcap",
            why: format!(
                "{source}: no two cases differ in piston.zeta or piston.pole_ratio alone, so there is no design curve to draw"
            ),
        }));
    }
    let say = |maxima: &[(f64, f64, f64)], held: &str, x: &str| {
        maxima
            .iter()
            .map(|(h, at, c)| format!("{x} = {at} ({c:.0} N·s/m) with {held} {h}"))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let mut charts = Vec::new();
    if !by_zeta.is_empty() {
        by_zeta.push(marker(
            "paper: maximum, ζ 0.18",
            vec![(PAPER_BEST_ZETA, 1.0)],
        ));
        charts.push(Chart {
            title: "FE damping against the pitch / piston length".into(),
            x_label: "ζ = pitch / piston length".into(),
            y_label: "damping / the curve's maximum".into(),
            log_x: false,
            y_names: &[],
            series: by_zeta,
        });
    }
    if !by_pole.is_empty() {
        let (best, range) = PAPER_BEST_POLE_RATIO;
        by_pole.push(marker("paper: maximum, 0.27", vec![(best, 1.0)]));
        by_pole.push(marker(
            "paper [24]: 0.21–0.29",
            range.iter().map(|&x| (x, 1.0)).collect(),
        ));
        charts.push(Chart {
            title: "FE damping against the iron-pole height / pitch".into(),
            x_label: "iron-pole height / pitch".into(),
            y_label: "damping / the curve's maximum".into(),
            log_x: false,
            y_names: &[],
            series: by_pole,
        });
    }
    Ok(Figure {
        id: "fig7a-design-curves".into(),
        title: "Fig. 7a: short-circuit damping against ζ and the iron-pole ratio (FE, 10 Hz, quarter pitch)".into(),
        paper: format!(
            "Paper: the damping peaks at ζ = 0.18, and against the iron-pole height / pitch at 0.27 \
             (within its ref. [24]'s 0.21–0.29). The FE sweep's maxima: {}{}{}. From {source}; \
             docs/fe.md says where and why they differ.",
            say(&zeta_max, "pole ratio", "ζ"),
            if zeta_max.is_empty() || pole_max.is_empty() { "" } else { "; " },
            say(&pole_max, "ζ", "pole ratio"),
        ),
        charts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// An FE sweep's table: the header `recd sweep` writes for `case = "fe"` with a zipped
    /// `design` axis, the cells made up (a curve over ζ peaking at 0.18, one over the pole
    /// ratio rising to 0.39, one failed case).
    fn fe_table(dir: &Path, rows: &[(&str, f64, f64, f64, f64)]) -> PathBuf {
        let mut text = String::from("case,case_id,design,piston.zeta,piston.pole_ratio,error");
        for c in crate::sweep::fe_case::FE_COLUMNS {
            text.push(',');
            text.push_str(c);
        }
        text.push('\n');
        for (k, (error, zeta, pole, short, open)) in rows.iter().enumerate() {
            let mut cells = vec![String::new(); crate::sweep::fe_case::FE_COLUMNS.len()];
            cells[0] = zeta.to_string();
            cells[1] = pole.to_string();
            cells[9] = short.to_string();
            cells[10] = open.to_string();
            text.push_str(&format!(
                "{k},{k:016x},d{k},,,{error},{}\n",
                cells.join(",")
            ));
        }
        let dir = dir.join("fe-sweep");
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(dir.join("results.csv"), text).expect("table");
        dir
    }

    #[test]
    fn an_fe_sweeps_table_draws_the_design_curves_beside_the_papers_optima() {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = fe_table(
            tmp.path(),
            &[
                ("", 0.12, 0.27, 700.0, 400.0),
                ("", 0.18, 0.27, 800.0, 480.0),
                ("", 0.24, 0.27, 600.0, 380.0),
                ("getdp: Newton did not converge", 0.30, 0.27, 0.0, 0.0),
                ("", 0.18, 0.21, 750.0, 470.0),
                ("", 0.18, 0.39, 900.0, 500.0),
            ],
        );
        let inputs = super::super::runs::gather(std::slice::from_ref(&dir)).expect("gather");
        assert_eq!(inputs.fe_sweep, Some(dir.join("results.csv")));
        assert_eq!(inputs.sweep, None, "an FE table is not Figs. 11-12's");
        let points = design_from_sweep(&dir.join("results.csv")).expect("points");
        assert_eq!(points.len(), 5, "the failed case is left out");
        let f = design_curves(&points, "t").expect("figure");
        assert_eq!(f.charts.len(), 2);
        let short = |chart: usize| {
            f.charts[chart]
                .series
                .iter()
                .find(|s| s.name.starts_with("short circuit"))
                .expect("series")
                .points
                .clone()
        };
        // Normalised by each curve's own maximum.
        assert_eq!(short(0), [(0.12, 0.875), (0.18, 1.0), (0.24, 0.75)]);
        assert_eq!(
            short(1),
            [(0.21, 750.0 / 900.0), (0.27, 800.0 / 900.0), (0.39, 1.0)]
        );
        assert!(f.paper.contains("ζ = 0.18 (800 N·s/m)"), "{}", f.paper);
        assert!(
            f.paper.contains("pole ratio = 0.39 (900 N·s/m)"),
            "{}",
            f.paper
        );
        let paper: Vec<&str> = f.charts[1].series.iter().map(|s| s.name.as_str()).collect();
        assert!(paper.iter().any(|n| n.contains("0.21–0.29")), "{paper:?}");
        // Each chart draws (as the page and its SVG files do).
        for c in &f.charts {
            let svg = super::super::html::svg(c).expect("svg");
            assert!(svg.contains("paper"), "{}", c.title);
        }
        // The electromagnetic part (short − open circuit), normalised by its own maximum too.
        let em = &f.charts[0].series[1];
        assert_eq!(em.points[1], (0.18, 1.0));

        // A sweep that holds both ratios has no curve to draw; a bad cell names its row.
        let flat = fe_table(tmp.path(), &[("", 0.18, 0.27, 800.0, 480.0)]);
        let points = design_from_sweep(&flat.join("results.csv")).expect("points");
        let e = design_curves(&points, "t").expect_err("no curve");
        assert!(e.to_string().contains("no design curve"), "{e}");
        let table = flat.join("results.csv");
        let text = std::fs::read_to_string(&table).expect("read");
        std::fs::write(&table, text.replace("800", "eight hundred")).expect("write");
        let e = design_from_sweep(&table).expect_err("bad cell");
        assert!(e.to_string().contains("row 2: `eight hundred`"), "{e}");
        assert!(e.is_bad_input());
    }
}
