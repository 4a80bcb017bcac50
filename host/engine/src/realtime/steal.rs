//! The CPU time the hypervisor took from this machine over a real-time run (`steal` in
//! `/proc/stat`), so that a user can tell a virtual machine's deadline misses from the loop's:
//! misses with steal of a few percent are the host's, not recd's.

/// The whole machine's CPU times, in clock ticks (`/proc/stat`'s first line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CpuTimes {
    /// `steal`.
    pub steal: u64,
    /// `user + nice + system + idle + iowait + irq + softirq + steal` (`guest` and
    /// `guest_nice` are already counted in `user` and `nice`).
    pub total: u64,
}

/// Reads the first line of `/proc/stat` (a line of numbers, read bounded), or None where there
/// is none (not Linux, no procfs).
pub fn read() -> Option<CpuTimes> {
    use std::io::{BufRead, Read};
    let file = std::fs::File::open("/proc/stat").ok()?;
    let mut line = String::new();
    std::io::BufReader::new(file.take(4096))
        .read_line(&mut line)
        .ok()?;
    parse_cpu_line(&line)
}

/// Parses `cpu  user nice system idle iowait irq softirq steal …`; None for another line or a
/// kernel too old to report steal.
pub fn parse_cpu_line(line: &str) -> Option<CpuTimes> {
    let mut fields = line.split_whitespace();
    if fields.next()? != "cpu" {
        return None;
    }
    let values: Vec<u64> = fields
        .take(8)
        .map(|f| f.parse().ok())
        .collect::<Option<_>>()?;
    if values.len() < 8 {
        return None;
    }
    Some(CpuTimes {
        steal: values[7],
        total: values.iter().sum(),
    })
}

/// Steal over a run: started before it, read after it.
#[derive(Debug, Clone, Copy)]
pub struct StealMeter {
    start: Option<CpuTimes>,
}

impl StealMeter {
    /// Reads the times now.
    pub fn start() -> Self {
        Self { start: read() }
    }

    /// Steal since [`StealMeter::start`], % of all CPU time; None where the times cannot be
    /// read or no clock tick has passed.
    pub fn steal_pct(&self) -> Option<f64> {
        steal_between(self.start?, read()?)
    }
}

/// Steal between two readings, % of all CPU time between them.
pub fn steal_between(a: CpuTimes, b: CpuTimes) -> Option<f64> {
    let total = b.total.checked_sub(a.total)?;
    let steal = b.steal.checked_sub(a.steal)?;
    (total > 0).then(|| steal as f64 / total as f64 * 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// proc(5)'s layout: the eighth number is steal. Between these two lines 1000 ticks passed
    /// (400 + 0 + 100 + 450 + 0 + 0 + 0 + 50), 50 of them stolen: 5%.
    #[test]
    fn steal_is_the_eighth_field_over_the_sum_of_the_first_eight() {
        let a = parse_cpu_line("cpu  1000 20 300 5000 10 0 5 100 0 0\n").expect("a");
        let b = parse_cpu_line("cpu  1400 20 400 5450 10 0 5 150 0 0\n").expect("b");
        assert_eq!(a.steal, 100);
        assert_eq!(a.total, 1000 + 20 + 300 + 5000 + 10 + 5 + 100);
        assert_eq!(steal_between(a, b), Some(5.0));
        assert_eq!(steal_between(a, a), None, "no tick passed");
        assert_eq!(
            parse_cpu_line("cpu0 1 2 3 4 5 6 7 8"),
            None,
            "a single CPU's line"
        );
        assert_eq!(parse_cpu_line("cpu  1 2 3 4"), None, "no steal field");
    }

    #[test]
    fn this_machine_s_times_read() {
        if std::path::Path::new("/proc/stat").exists() {
            let t = read().expect("/proc/stat's first line");
            assert!(t.total >= t.steal);
        }
    }
}
