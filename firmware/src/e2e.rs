//! E2E supervision of one received identifier (SPEC §4): a saturating error counter, +1 per bad
//! CRC, repeated or skipped alive counter, −1 per good frame; the fault is raised at the
//! threshold (default 5).

/// What the supervisor concluded about one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Fresh and in sequence: use it.
    Good,
    /// Fresh, but frames were lost in between (counted): use it.
    Skipped,
    /// Same counter as the previous frame: a replay or a stuck sender (counted): drop it.
    Repeated,
    /// Failed the CRC or the decoder (counted): drop it.
    Corrupted,
}

impl Verdict {
    /// Whether the frame's data may be used.
    pub const fn accept(self) -> bool {
        matches!(self, Verdict::Good | Verdict::Skipped)
    }
}

/// Supervision state of one identifier.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct E2eChannel {
    last_counter: Option<u8>,
    error_count: u8,
    total_errors: u32,
}

/// Saturation value of the error counter.
pub const ERROR_COUNT_MAX: u8 = 15;

impl E2eChannel {
    /// A channel that has seen nothing yet.
    pub const fn new() -> Self {
        Self {
            last_counter: None,
            error_count: 0,
            total_errors: 0,
        }
    }

    fn bad(&mut self) {
        self.error_count = self.error_count.saturating_add(1).min(ERROR_COUNT_MAX);
        self.total_errors = self.total_errors.saturating_add(1);
    }

    /// A frame that failed its CRC or its decoding.
    pub fn corrupted(&mut self) -> Verdict {
        self.bad();
        Verdict::Corrupted
    }

    /// A frame that passed its CRC, with its alive counter.
    pub fn received(&mut self, counter: u8) -> Verdict {
        let counter = counter & 0x0F;
        let verdict = match self.last_counter {
            None => Verdict::Good,
            Some(last) if counter == last => Verdict::Repeated,
            Some(last) if counter == (last + 1) & 0x0F => Verdict::Good,
            Some(_) => Verdict::Skipped,
        };
        match verdict {
            Verdict::Good => self.error_count = self.error_count.saturating_sub(1),
            _ => self.bad(),
        }
        if verdict.accept() {
            self.last_counter = Some(counter);
        }
        verdict
    }

    /// Current value of the saturating counter.
    pub const fn error_count(&self) -> u8 {
        self.error_count
    }

    /// All errors ever counted on this identifier.
    pub const fn total_errors(&self) -> u32 {
        self.total_errors
    }

    /// Whether the count has reached `threshold`.
    pub const fn faulted(&self, threshold: u8) -> bool {
        self.error_count >= threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_replay_skip_and_recovery() {
        let mut ch = E2eChannel::new();
        assert_eq!(ch.received(14), Verdict::Good);
        assert_eq!(ch.received(15), Verdict::Good);
        assert_eq!(ch.received(0), Verdict::Good); // wraps mod 16
        assert_eq!(ch.received(0), Verdict::Repeated);
        assert_eq!(ch.received(3), Verdict::Skipped);
        assert_eq!(ch.error_count(), 2);
        assert_eq!(ch.corrupted(), Verdict::Corrupted);
        assert_eq!(ch.error_count(), 3);
        assert_eq!(ch.received(4), Verdict::Good);
        assert_eq!(ch.error_count(), 2);
        assert_eq!(ch.total_errors(), 3);
    }

    #[test]
    fn fault_at_five_and_saturation() {
        let mut ch = E2eChannel::new();
        for k in 0..4 {
            ch.corrupted();
            assert!(!ch.faulted(5), "after {}", k + 1);
        }
        ch.corrupted();
        assert!(ch.faulted(5));
        for _ in 0..100 {
            ch.corrupted();
        }
        assert_eq!(ch.error_count(), ERROR_COUNT_MAX);
        // 11 good frames bring 15 below 5.
        ch.received(0);
        for c in 1..=10u8 {
            ch.received(c);
        }
        assert_eq!(ch.error_count(), 4);
        assert!(!ch.faulted(5));
    }
}
