//! `recd replay`'s report as the command prints it: the text form, and when a run that has a
//! report still fails (a verification that compared nothing, a mismatch).

use super::{run, ReplayOptions, ReplaySummary};
use crate::error::HostError;
use crate::spec::ReplaySpec;

/// `recd replay`: the report, as text or JSON; exit 1 when a verification compared nothing or
/// found a mismatch.
pub fn command(spec: &ReplaySpec, json: bool) -> Result<crate::render::Output, HostError> {
    let plan = spec.plan()?;
    let options = ReplayOptions {
        progress: !json,
        whole_log: false,
    };
    let summary = run(&plan, &options)?;
    let failure = if summary.verified && (summary.frames_out == 0 || summary.frames_compared == 0) {
        // A check that compared nothing is no pass: a log without the firmware's frames.
        Some(format!(
            "replay: {}: the log holds no firmware frames to compare ({} messages, {} frames in): nothing was checked",
            plan.log.display(),
            summary.messages_recovered,
            summary.frames_in
        ))
    } else if summary.mismatches > 0 {
        Some(format!(
            "replay --verify: {} of {} frames differ from the log (first at t = {:.3} s, id {})",
            summary.mismatches,
            summary.frames_compared,
            summary.first_mismatches.first().map_or(0.0, |m| m.t_s),
            summary
                .first_mismatches
                .first()
                .map_or("-", |m| m.id.as_str())
        ))
    } else {
        None
    };
    Ok(crate::runs::output(&summary, json, failure))
}

impl crate::runs::Report for ReplaySummary {
    fn to_text(&self) -> String {
        text(self)
    }
}

/// The text report.
fn text(s: &ReplaySummary) -> String {
    let mut out = format!(
        "{} ({}): {} messages recovered{}, {:.3} s simulated; {} frames in, {} out\n",
        s.log,
        s.format,
        s.messages_recovered,
        s.truncated
            .as_ref()
            .map_or(String::new(), |t| format!(" (truncated: {t})")),
        s.sim_time_s,
        s.frames_in,
        s.frames_out
    );
    if s.verified {
        out.push_str(&format!(
            "verify with {}: {} ticks, {} frames compared, {} mismatches ({:.0}x real time)\n",
            s.params_source, s.ticks, s.frames_compared, s.mismatches, s.throughput
        ));
        for m in &s.first_mismatches {
            out.push_str(&format!(
                "  t = {:.3} s  id {}  logged {}  replayed {}{}\n",
                m.t_s,
                m.id,
                m.logged.as_deref().unwrap_or("(none)"),
                m.replayed.as_deref().unwrap_or("(none)"),
                if m.signals.is_empty() {
                    String::new()
                } else {
                    format!("  ({})", m.signals.join("; "))
                }
            ));
        }
    }
    if let Some(m) = &s.m4 {
        out.push_str(&format!("{m}\n"));
    }
    out
}
