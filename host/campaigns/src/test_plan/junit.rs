//! JUnit XML of a plan's results, as CI systems read it: one `<testsuite>` per step, one
//! `<testcase>` per check, a `<failure>` with the measured value and the limit for a check that
//! failed, an `<error>` for each check of a step that timed out or was interrupted (why it was
//! stopped), a `<skipped>` for those of a step not run, and the step's command line and log in
//! `<system-out>`.

use super::{StepResult, TestReport, Verdict};

/// XML text escaping (attributes and content).
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            // XML 1.0 has no other control characters.
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\r' | '\t') => o.push(' '),
            c => o.push(c),
        }
    }
    o
}

fn count(s: &StepResult, v: Verdict) -> usize {
    s.checks.iter().filter(|c| c.verdict == v).count()
}

fn suite(plan: &str, s: &StepResult) -> String {
    let failures = count(s, Verdict::Failed);
    let errors = count(s, Verdict::Error);
    let skipped = count(s, Verdict::Skipped);
    let per_check = s.wall_time_s / s.checks.len().max(1) as f64;
    let mut x = format!(
        "  <testsuite name=\"{}\" tests=\"{}\" failures=\"{failures}\" errors=\"{errors}\" skipped=\"{skipped}\" time=\"{:.3}\">\n",
        esc(&s.name),
        s.checks.len(),
        s.wall_time_s
    );
    for c in &s.checks {
        x.push_str(&format!(
            "    <testcase classname=\"{}.{}\" name=\"{}\" time=\"{per_check:.3}\"",
            esc(plan),
            esc(&s.name),
            esc(&c.check)
        ));
        let why = s.error.as_deref().unwrap_or_default();
        match c.verdict {
            Verdict::Passed => x.push_str("/>\n"),
            Verdict::Failed => {
                let message = format!("measured {}, limit {}", c.outcome.measured, c.outcome.limit);
                let detail = if why.is_empty() {
                    String::new()
                } else {
                    format!("the step failed: {why}")
                };
                x.push_str(&format!(
                    ">\n      <failure type=\"check\" message=\"{}\">{}</failure>\n    </testcase>\n",
                    esc(&message),
                    esc(&detail)
                ));
            }
            Verdict::Error => x.push_str(&format!(
                ">\n      <error type=\"{}\" message=\"{}\">limit {}</error>\n    </testcase>\n",
                match s.end {
                    super::StepEnd::Interrupted => "interrupted",
                    _ => "timeout",
                },
                esc(why),
                esc(&c.outcome.limit)
            )),
            Verdict::Skipped => x.push_str(&format!(
                ">\n      <skipped message=\"{}\"/>\n    </testcase>\n",
                esc(why)
            )),
        }
    }
    x.push_str(&format!(
        "    <system-out>recd {}\nexit status {}\nlog {}</system-out>\n  </testsuite>\n",
        esc(&s.command.join(" ")),
        s.exit_status
            .map_or_else(|| "none (killed)".into(), |c| c.to_string()),
        esc(&s
            .log
            .as_ref()
            .map_or_else(|| "-".into(), |p| p.display().to_string()))
    ));
    x
}

/// The whole document.
pub fn document(r: &TestReport) -> String {
    let mut x = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"{}\" tests=\"{}\" failures=\"{}\" errors=\"{}\" skipped=\"{}\" time=\"{:.3}\">\n",
        esc(&r.plan),
        r.checks,
        r.failed,
        r.errors,
        r.skipped,
        r.wall_time_s
    );
    for s in &r.steps {
        x.push_str(&suite(&r.plan, s));
    }
    x.push_str("</testsuites>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped() {
        assert_eq!(
            esc("a < 1 & \"b\" > 'c'\u{1}"),
            "a &lt; 1 &amp; &quot;b&quot; &gt; &apos;c&apos; "
        );
    }
}
