//! The firmware's clock when it runs on a bus: sample-synchronous, with a free-running fallback.
//!
//! On the damper's controller the control tick is the ADC sample interrupt; on the bus, the
//! stage's PHASE_CURRENT frame (sent after PHASE_VOLTAGE, and after any HOST_CONTROL or
//! STAGE_STATUS of the same tick) marks a sample. So [`Node`] ticks the core when a PHASE_CURRENT
//! frame for its corner arrives, at firmware time `previous tick + 1 ms`, having handed it every
//! frame received since the previous tick. When no sample arrives for `fallback_us` of wall time,
//! it ticks on its own clock instead, at `previous tick + elapsed wall time`, so silences are
//! detected (sensor timeout, host timeout) as on hardware.
//!
//! The firmware time starts at the first frame received: before any traffic the node does not
//! tick (the power stage powers up shorted, so the silent firmware is safe). With a lockstep host
//! whose ticks all carry samples, the firmware sees exactly the time line of the in-process loop.
//! Both wall time and firmware time are arguments: still no clock is read here.

use crate::core::{Firmware, Outbox};
use crate::protocol::{Frame, Kind};

/// A firmware core with its bus clock.
#[derive(Debug, Clone)]
pub struct Node {
    fw: Firmware,
    tick_us: u64,
    fallback_us: u64,
    last: Option<(u64, u64)>,
    started: bool,
}

impl Node {
    /// `tick_us`: the sample period (1000); `fallback_us`: wall time without a sample after which
    /// the node ticks on its own.
    pub fn new(fw: Firmware, tick_us: u64, fallback_us: u64) -> Self {
        Self {
            fw,
            tick_us,
            fallback_us: fallback_us.max(1),
            last: None,
            started: false,
        }
    }

    /// The core.
    pub fn firmware(&self) -> &Firmware {
        &self.fw
    }

    /// The core, mutably (bus errors).
    pub fn firmware_mut(&mut self) -> &mut Firmware {
        &mut self.fw
    }

    /// Firmware time at which the frames received now will be processed (the next tick), µs.
    pub fn next_now_us(&self) -> u64 {
        self.next_now()
    }

    /// Firmware time of the last tick, µs (None before the first).
    pub fn last_tick_us(&self) -> Option<u64> {
        self.last.map(|(now, _)| now)
    }

    /// Firmware time of the next sample tick, µs.
    fn next_now(&self) -> u64 {
        self.last.map_or(0, |(now, _)| now + self.tick_us)
    }

    /// A received frame at wall time `wall_us`; returns the tick's output when it was a sample.
    pub fn on_frame(&mut self, wall_us: u64, frame: &Frame) -> Option<Outbox> {
        self.started = true;
        let now = self.next_now();
        self.fw.on_frame(now, frame);
        if Kind::from_id(frame.id, self.fw.config().corner) == Some(Kind::PhaseCurrent) {
            self.last = Some((now, wall_us));
            return Some(self.fw.tick(now));
        }
        None
    }

    /// Wall time at which [`Node::poll`] will tick on its own, µs (None before any traffic).
    pub fn deadline_us(&self) -> Option<u64> {
        if !self.started {
            return None;
        }
        Some(self.last.map_or(0, |(_, wall)| wall) + self.fallback_us)
    }

    /// Called when no frame arrived by the deadline: ticks on the node's own clock if it is due.
    pub fn poll(&mut self, wall_us: u64) -> Option<Outbox> {
        let deadline = self.deadline_us()?;
        if wall_us < deadline {
            return None;
        }
        let now = match self.last {
            Some((now, wall)) => now + wall_us.saturating_sub(wall).max(self.tick_us),
            None => 0,
        };
        self.last = Some((now, wall_us));
        Some(self.fw.tick(now))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{encode, Message, PhaseCurrent, PhaseVoltage};
    use crate::{Config, Corner, State};

    fn node(fallback_us: u64) -> Node {
        let cfg = Config::example();
        Node::new(Firmware::new(cfg), 1000, fallback_us)
    }

    fn pair(k: u8) -> [Frame; 2] {
        let c = Corner::default();
        [
            encode(&Message::PhaseVoltage(PhaseVoltage::default()), c, k),
            encode(&Message::PhaseCurrent(PhaseCurrent::default()), c, k),
        ]
    }

    #[test]
    fn ticks_on_samples_then_falls_back_to_its_own_clock() {
        let mut n = node(2_000);
        assert_eq!(n.poll(1_000_000), None, "no tick before any traffic");
        // Fast samples (lockstep): one tick per PHASE_CURRENT, 1 ms apart in firmware time.
        for k in 0..10u8 {
            let [v, i] = pair(k);
            assert!(n.on_frame(u64::from(k) * 10, &v).is_none());
            assert!(n.on_frame(u64::from(k) * 10 + 5, &i).is_some());
        }
        assert_eq!(n.firmware().state(), State::Standby);
        // Silence: own ticks every 2 ms of wall time; the sensor timeout (> 5 ms) trips.
        let mut wall = 95;
        let mut tripped = None;
        for _ in 0..10 {
            wall = n.deadline_us().expect("deadline");
            n.poll(wall);
            if n.firmware().state() == State::Fault {
                tripped = Some(wall);
                break;
            }
        }
        assert!(
            tripped.is_some(),
            "sensor silence never detected (last poll at {wall})"
        );
        assert!(n
            .firmware()
            .faults()
            .contains(crate::Faults::SENSOR_TIMEOUT));
    }
}
