//! The tests' one retry: a real-time run that a stall of the machine (or the starved emulated
//! guest) disturbed is run again once, and the test fails when that one is disturbed too.
//! Lockstep tests never retry: their results do not depend on timing.

/// Runs `attempt(1)`, and `attempt(2)` if the first was disturbed; returns the first `Ok` value.
/// An `Err` carries a disturbed attempt's figures, printed with `what`; a second disturbed
/// attempt fails the test, naming both attempts' figures.
pub fn real_time_attempts<T>(what: &str, mut attempt: impl FnMut(u32) -> Result<T, String>) -> T {
    let mut disturbed = Vec::new();
    let mut n = 1;
    loop {
        match attempt(n) {
            Ok(v) => return v,
            Err(figures) => {
                eprintln!("  {what}, attempt {n}: disturbed ({figures})");
                disturbed.push(figures);
                assert!(
                    disturbed.len() < 2,
                    "{what}: {} of {n} attempts disturbed: {disturbed:?}",
                    disturbed.len()
                );
            }
        }
        n += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::real_time_attempts;

    #[test]
    fn the_first_good_attempt_is_returned() {
        let mut calls = Vec::new();
        let v = real_time_attempts("t", |n| {
            calls.push(n);
            if n == 2 {
                Ok(n * 10)
            } else {
                Err(format!("late {n}"))
            }
        });
        assert_eq!((v, calls), (20, vec![1, 2]));
        let mut calls = 0;
        assert_eq!(
            real_time_attempts("t", |n| {
                calls += 1;
                Ok::<_, String>(n)
            }),
            1
        );
        assert_eq!(calls, 1, "a good first attempt is not repeated");
    }

    #[test]
    #[should_panic(expected = "t: 2 of 2 attempts disturbed: [\"late 1\", \"late 2\"]")]
    fn two_disturbed_attempts_fail() {
        real_time_attempts::<()>("t", |n| {
            assert!(n <= 2, "no third attempt");
            Err(format!("late {n}"))
        });
    }
}
