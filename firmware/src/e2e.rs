//! E2E supervision of one received identifier (docs/contract.md §3.4): a saturating error counter,
//! +1 per bad CRC, repeated, skipped or out-of-sequence alive counter, −1 per good frame; the fault
//! is raised at the threshold (default 5).
//!
//! The alive counter is 4 bits (0–15, +1 mod 16 per frame). Of a frame that passed its CRC, the
//! distance `Δ = (counter − last) mod 16` from the last counter whose data were used decides, as
//! in AUTOSAR E2E profile 1 with `MaxDeltaCounter` = [`MAX_DELTA_COUNTER`]:
//!
//! | Δ | verdict | data used | counted |
//! |---|---|---|---|
//! | 1 | [`Verdict::Good`] | yes | −1 |
//! | 2 ..= `MAX_DELTA_COUNTER` | [`Verdict::Skipped`]: frames were lost | yes | +1 |
//! | 0 | [`Verdict::Repeated`]: a replay or a stuck sender | no | +1 |
//! | otherwise | [`Verdict::WrongSequence`]: older than the last, or too far ahead | no | +1 |
//!
//! After a wrong sequence the channel synchronises on that counter (its data still unused), so a
//! sender that restarted is followed again from its next frame on, and one stale frame costs two
//! counted errors (itself and the genuine frame after it), never a reset.

/// What the supervisor concluded about one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Fresh and in sequence: use it.
    Good,
    /// Fresh, but frames were lost in between (counted): use it.
    Skipped,
    /// Same counter as the previous frame: a replay or a stuck sender (counted): drop it.
    Repeated,
    /// Older than the last frame used, or further ahead than [`MAX_DELTA_COUNTER`] (counted):
    /// drop it. Also: a frame whose content is out of order in itself (a clock going back in
    /// time).
    WrongSequence,
    /// Failed the CRC or the decoder (counted): drop it.
    Corrupted,
}

impl Verdict {
    /// Whether the frame's data may be used.
    pub const fn accept(self) -> bool {
        matches!(self, Verdict::Good | Verdict::Skipped)
    }
}

/// The largest alive-counter step whose frame is still used (AUTOSAR E2E's `MaxDeltaCounter`):
/// up to two frames lost in between. At the 1 ms sensor period that is 3 ms of the 5 ms sensor
/// timeout; a larger jump is more likely a stale, replayed or restarted sender than loss on a
/// bus, and its data are not used.
pub const MAX_DELTA_COUNTER: u8 = 3;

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

    /// A frame that passed its CRC but whose content is out of order (a clock earlier than the
    /// last one): counted, its data not used, the alive counter left as it was.
    pub fn out_of_order(&mut self) -> Verdict {
        self.bad();
        Verdict::WrongSequence
    }

    /// What [`E2eChannel::received`] would conclude of `counter`, without taking it in.
    pub const fn check(&self, counter: u8) -> Verdict {
        let counter = counter & 0x0F;
        match self.last_counter {
            None => Verdict::Good,
            Some(last) => match counter.wrapping_sub(last) & 0x0F {
                0 => Verdict::Repeated,
                1 => Verdict::Good,
                d if d <= MAX_DELTA_COUNTER => Verdict::Skipped,
                _ => Verdict::WrongSequence,
            },
        }
    }

    /// A frame that passed its CRC, with its alive counter.
    pub fn received(&mut self, counter: u8) -> Verdict {
        let verdict = self.check(counter);
        match verdict {
            Verdict::Good => self.error_count = self.error_count.saturating_sub(1),
            _ => self.bad(),
        }
        if !matches!(verdict, Verdict::Repeated) {
            self.last_counter = Some(counter & 0x0F);
        }
        verdict
    }

    /// The alive counter of the last frame in sequence (None before the first).
    pub const fn last_counter(&self) -> Option<u8> {
        self.last_counter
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

/// Supervision of the lockstep clock (SIM_CLOCK, feature `sim-clock`): its alive counter as on
/// any identifier, and its time, which only goes forward. A clock earlier than the last one used
/// (or at the same time, unless it is the end of the simulation) is a wrong sequence: counted,
/// its time not used, the alive counter left as it was. Never a reset: a new simulation is the
/// driver's decision ([`crate::driver`]), taken only after the last one ended.
#[cfg(feature = "sim-clock")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClockChannel {
    channel: E2eChannel,
    last_time_us: Option<u64>,
}

#[cfg(feature = "sim-clock")]
impl ClockChannel {
    /// A clock channel that has seen nothing yet.
    pub const fn new() -> Self {
        Self {
            channel: E2eChannel::new(),
            last_time_us: None,
        }
    }

    /// What [`ClockChannel::received`] would conclude, without taking the clock in.
    pub const fn check(&self, counter: u8, time_us: u64, end: bool) -> Verdict {
        if !self.in_order(time_us, end) {
            return Verdict::WrongSequence;
        }
        self.channel.check(counter)
    }

    /// A clock frame that passed its CRC.
    pub fn received(&mut self, counter: u8, time_us: u64, end: bool) -> Verdict {
        if !self.in_order(time_us, end) {
            return self.channel.out_of_order();
        }
        let verdict = self.channel.received(counter);
        if verdict.accept() {
            self.last_time_us = Some(time_us);
        }
        verdict
    }

    /// Whether a clock at `time_us` comes after the last one used.
    const fn in_order(&self, time_us: u64, end: bool) -> bool {
        match self.last_time_us {
            Some(last) => time_us > last || (end && time_us == last),
            None => true,
        }
    }

    /// A clock frame that failed its CRC or its decoding.
    pub fn corrupted(&mut self) -> Verdict {
        self.channel.corrupted()
    }

    /// The alive counter of the last clock in sequence.
    pub const fn last_counter(&self) -> Option<u8> {
        self.channel.last_counter()
    }

    /// The time of the last clock used, µs.
    pub const fn last_time_us(&self) -> Option<u64> {
        self.last_time_us
    }

    /// The counters of the identifier.
    pub const fn channel(&self) -> &E2eChannel {
        &self.channel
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
        assert_eq!(ch.received(3), Verdict::Skipped); // two lost: still used
        assert_eq!(ch.error_count(), 2);
        assert_eq!(ch.corrupted(), Verdict::Corrupted);
        assert_eq!(ch.error_count(), 3);
        assert_eq!(ch.received(4), Verdict::Good);
        assert_eq!(ch.error_count(), 2);
        assert_eq!(ch.total_errors(), 3);
    }

    /// AUTOSAR's MaxDeltaCounter: a counter older than the last one, or more than
    /// `MAX_DELTA_COUNTER` ahead, is a wrong sequence whose data are not used; the channel then
    /// follows the sender from its next frame.
    #[test]
    fn older_or_too_far_ahead_is_a_wrong_sequence() {
        let mut ch = E2eChannel::new();
        assert_eq!(ch.received(5), Verdict::Good);
        assert_eq!(ch.received(8), Verdict::Skipped, "Δ = 3 = MaxDeltaCounter");
        assert_eq!(ch.received(12), Verdict::WrongSequence, "Δ = 4");
        assert!(!ch.check(12).accept());
        assert_eq!(ch.received(13), Verdict::Good, "synchronised on 12");
        assert_eq!(ch.received(12), Verdict::WrongSequence, "older: Δ = 15");
        assert_eq!(ch.received(13), Verdict::Good);
        // Wrapping: 15 → 1 is Δ = 2.
        let mut ch = E2eChannel::new();
        ch.received(15);
        assert_eq!(ch.received(1), Verdict::Skipped);
        assert_eq!(ch.received(0), Verdict::WrongSequence);
        assert_eq!(ch.total_errors(), 2);
        // Out of order content: counted, the counter unchanged.
        assert_eq!(ch.out_of_order(), Verdict::WrongSequence);
        assert_eq!(ch.last_counter(), Some(0));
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
