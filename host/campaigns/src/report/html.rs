//! The report page: inline CSS, inline SVG charts drawn with `plotters`, nothing fetched.

use super::figures::{Chart, Figure, Style};
use super::runs::PlanVerdicts;
use crate::error::CampaignError;
use plotters::prelude::*;

/// What the page shows.
pub struct Page<'a> {
    /// Plan verdicts.
    pub plans: &'a [PlanVerdicts],
    /// Logged runs.
    pub runs: &'a [Figure],
    /// The paper's figures.
    pub paper: &'a [Figure],
    /// The CSV folder's name, relative to the page.
    pub data_dir_name: &'a str,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const PALETTE: [RGBColor; 7] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

fn range(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if log {
        return (lo, hi.max(lo * 1.01));
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

fn draw_err<E: std::fmt::Debug>(e: E) -> CampaignError {
    CampaignError::Chart(format!("{e:?}"))
}

/// A line's points without the inner points of each run of equal values: the same line drawn
/// (a held R_L or state over 2,000 ticks is two points, not 2,000).
fn without_flat_interiors(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if let [.., a, b] = out[..] {
            if a.1 == b.1 && b.1 == p.1 {
                out.pop();
            }
        }
        out.push(p);
    }
    out
}

/// The width of a histogram's bars: the spacing of their edges (1 for a single bar).
fn bar_width(points: &[(f64, f64)]) -> f64 {
    match points {
        [a, b, ..] if b.0 > a.0 => b.0 - a.0,
        _ => 1.0,
    }
}

/// A chart's SVG size, px, and the legend strip's width within it.
const SVG_W: u32 = 700;
const SVG_H: u32 = 360;
const LEGEND_W: u32 = 140;

/// The series' names and marks, one per line, in the strip `key` beside the plot.
fn legend<DB: DrawingBackend>(
    key: &DrawingArea<DB, plotters::coord::Shift>,
    chart: &Chart,
) -> Result<(), CampaignError> {
    for (i, s) in chart.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let y = 48 + 18 * i as i32;
        match s.style {
            Style::Line => key
                .draw(&PathElement::new(
                    vec![(4, y), (22, y)],
                    color.stroke_width(2),
                ))
                .map_err(draw_err)?,
            Style::Points => key
                .draw(&Circle::new((13, y), 4, color.filled()))
                .map_err(draw_err)?,
            Style::Bars => key
                .draw(&Rectangle::new([(6, y - 5), (20, y + 5)], color.filled()))
                .map_err(draw_err)?,
        }
        key.draw(&Text::new(
            s.name.clone(),
            (28, y - 6),
            ("sans-serif", 11).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// The X and Y ranges a chart's axes span: its data's, padded (a bar reaches from 0 to its
/// value and from its edge to the next); a chart of named states, all of them.
fn axis_ranges(chart: &Chart) -> ((f64, f64), (f64, f64)) {
    let xs = chart.series.iter().flat_map(|s| {
        let w = if s.style == Style::Bars {
            bar_width(&s.points)
        } else {
            0.0
        };
        s.points.iter().flat_map(move |p| [p.0, p.0 + w])
    });
    let ys = chart.series.iter().flat_map(|s| {
        let base = if s.style == Style::Bars {
            0.0
        } else {
            f64::NAN
        };
        s.points.iter().flat_map(move |p| [p.1, base])
    });
    let y = if chart.y_names.is_empty() {
        range(ys, false)
    } else {
        (-0.5, chart.y_names.len() as f64 - 0.5)
    };
    (range(xs, chart.log_x), y)
}

/// One chart as an SVG document.
pub fn svg(chart: &Chart) -> Result<String, CampaignError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (SVG_W, SVG_H)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        // The legend has a strip of its own right of the plot: it never covers a point.
        let (plot, key) = root.split_horizontally(SVG_W - LEGEND_W);
        legend(&key, chart)?;
        let ((x0, x1), (y0, y1)) = axis_ranges(chart);
        let names = chart.y_names;
        // A chart of states labels its integers by name, nothing between them.
        let y_text = |y: &f64| {
            let k = y.round();
            let name = names
                .get(k as usize)
                .filter(|_| (y - k).abs() < 1e-6 && k >= 0.0);
            name.map_or_else(String::new, |n| (*n).to_string())
        };
        let mut b = ChartBuilder::on(&plot);
        b.caption(&chart.title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64);
        macro_rules! body {
            ($c:expr) => {{
                let mut c = $c;
                let mut mesh = c.configure_mesh();
                if !names.is_empty() {
                    mesh.y_labels(names.len()).y_label_formatter(&y_text);
                }
                mesh.x_desc(chart.x_label.as_str())
                    .y_desc(chart.y_label.as_str())
                    .label_style(("sans-serif", 12))
                    .draw()
                    .map_err(draw_err)?;
                for (i, s) in chart.series.iter().enumerate() {
                    let color = PALETTE[i % PALETTE.len()];
                    let pts = s
                        .points
                        .iter()
                        .copied()
                        .filter(|p| p.0.is_finite() && p.1.is_finite());
                    match s.style {
                        Style::Line => c
                            .draw_series(LineSeries::new(
                                without_flat_interiors(pts),
                                color.stroke_width(2),
                            ))
                            .map_err(draw_err)?,
                        Style::Points => c
                            .draw_series(pts.map(|p| Circle::new(p, 4, color.filled())))
                            .map_err(draw_err)?,
                        Style::Bars => {
                            let w = bar_width(&s.points);
                            c.draw_series(pts.filter(|p| p.1 != 0.0).map(|p| {
                                Rectangle::new([(p.0, 0.0), (p.0 + w, p.1)], color.filled())
                            }))
                            .map_err(draw_err)?
                        }
                    };
                }
            }};
        }
        if chart.log_x {
            body!(b
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(draw_err)?);
        } else {
            body!(b.build_cartesian_2d(x0..x1, y0..y1).map_err(draw_err)?);
        }
        root.present().map_err(draw_err)?;
    }
    Ok(out)
}

fn figure(f: &Figure, data_dir: &str) -> Result<String, CampaignError> {
    let mut s = format!(
        "<section class=\"figure\" id=\"{}\">\n<h3>{}</h3>\n<div class=\"charts\">\n",
        esc(&f.id),
        esc(&f.title)
    );
    for c in &f.charts {
        s.push_str(&svg(c)?);
        s.push('\n');
    }
    s.push_str(&format!(
        "</div>\n<p class=\"paper\">{}</p>\n<p class=\"data\">Data: <a href=\"{}/{}.csv\">{}.csv</a></p>\n</section>\n",
        esc(&f.paper),
        esc(data_dir),
        esc(&f.id),
        esc(&f.id)
    ));
    Ok(s)
}

fn verdicts(p: &PlanVerdicts) -> String {
    let failed = p.rows.iter().filter(|r| !r.4).count();
    let mut s = format!(
        "<section class=\"plan\"><h3>Plan {} ({}) — {} of {} checks passed</h3>\n<table>\n<tr><th>step</th><th>check</th><th>measured</th><th>limit</th><th>verdict</th></tr>\n",
        esc(&p.name),
        esc(&p.dir.display().to_string()),
        p.rows.len() - failed,
        p.rows.len()
    );
    for (step, check, measured, limit, passed) in &p.rows {
        let key = super::numbers::key_of(check);
        let measured = super::numbers::measured(key, measured, limit);
        let limit = super::numbers::limit(key, limit);
        s.push_str(&format!(
            "<tr class=\"{}\"><td>{}</td><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            if *passed { "pass" } else { "fail" },
            esc(step),
            esc(check),
            esc(&measured),
            esc(&limit),
            if *passed { "pass" } else { "FAIL" }
        ));
    }
    s.push_str("</table></section>\n");
    s
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1480px;color:#222}\
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em}\
.charts{display:flex;flex-wrap:wrap;gap:1em}.charts svg{border:1px solid #ddd}\
.paper{background:#f6f6f0;padding:.6em;border-left:4px solid #bba}\
table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:.2em .5em;text-align:left}\
tr.pass td:last-child{color:#186a18}tr.fail td{background:#fde8e8}tr.fail td:last-child{color:#b00;font-weight:bold}";

/// The whole page.
pub fn page(p: &Page<'_>) -> Result<String, CampaignError> {
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>recd report</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>REC damper HIL: report</h1>\n<p>recd {}. Every chart is drawn from this build's models and logs; each figure's data is a CSV in <code>{}/</code>.</p>\n",
        env!("CARGO_PKG_VERSION"),
        esc(p.data_dir_name)
    );
    if !p.plans.is_empty() {
        s.push_str("<h2>Test plans</h2>\n");
        for plan in p.plans {
            s.push_str(&verdicts(plan));
        }
    }
    if !p.runs.is_empty() {
        s.push_str("<h2>Logged runs</h2>\n");
        for f in p.runs {
            s.push_str(&figure(f, p.data_dir_name)?);
        }
    }
    s.push_str("<h2>The paper's figures, from this code</h2>\n");
    for f in p.paper {
        s.push_str(&figure(f, p.data_dir_name)?);
    }
    s.push_str("</body>\n</html>\n");
    Ok(s)
}
