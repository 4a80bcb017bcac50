//! The bench's phases and the one place they change: [`Phase::next`], a single `match` on
//! (phase, event), as the firmware's state machine is. The loop (`super::run`) does the work of
//! a tick for the phase it is in and reports what happened as an [`Event`].
//!
//! ```text
//!  Arm ──Armed──▶ RampIn ──t > ramp──▶ Profile ──t ≥ end − ramp──▶ RampOut ──End──▶ Done
//!   │               │                    │                           │
//!   └───────────────┴──FeedbackLost / LimitBroken (the hold is out)──┴──▶ Hold
//!   any running phase ──Stop (SIGINT/SIGTERM)──▶ Done
//! ```

use crate::devices::rig::RAMP_S;

/// Where a bench run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Before the profile: the rig held at rest (a setpoint each tick, so the rig and its stage
    /// run at the tick rate) and HOST_CONTROL enabling the firmware, with a fault reset while it
    /// reports Fault, until it reports Active ([`super::ARM_MAX_MS`] at most). Not logged.
    Arm,
    /// The first [`RAMP_S`] of the profile: a kinematic profile's amplitude ramps in; the quarter
    /// car is already in the loop. Not measured.
    RampIn,
    /// The measuring window: the profile at full amplitude, or the quarter car in the loop.
    Profile,
    /// The last [`RAMP_S`]: a kinematic profile's amplitude ramps out; the quarter car lets go
    /// and the rig goes back to centre from where the car left it. Not measured.
    RampOut,
    /// The rig was told to hold where it was last sent (lost feedback, or a command that would
    /// break a rig limit): the run is over and exits 1.
    Hold,
    /// The profile ran to its end, or a stop was asked for.
    Done,
}

/// What a tick found, for [`Phase::next`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The start of a tick of the profile at its time `t_s` (0 at the end of arming), in a run of
    /// `duration_s`: the ramps' edges are crossed on these.
    Tick {
        /// Profile time, s.
        t_s: f64,
        /// The profile's duration, ramps included, s.
        duration_s: f64,
    },
    /// The profile's last tick is done.
    End,
    /// Arming is over: the firmware reports Active, or no firmware answered, or the arming time
    /// is up.
    Armed,
    /// RIG_FEEDBACK stopped: the hold has been sent.
    FeedbackLost,
    /// A command would have broken a rig limit: the hold has been sent instead.
    LimitBroken,
    /// SIGINT or SIGTERM.
    Stop,
}

impl Phase {
    /// The phase after `event`, and why it changed (None: it did not).
    pub fn next(self, event: Event) -> (Phase, Option<&'static str>) {
        use Phase::*;
        match (self, event) {
            (Hold | Done, _) => (self, None),
            (_, Event::Stop) => (Done, Some("stop requested")),
            (_, Event::FeedbackLost) => (Hold, Some("RIG_FEEDBACK lost")),
            (_, Event::LimitBroken) => (Hold, Some("rig limit")),
            (Arm, Event::Armed) => (RampIn, Some("armed")),
            (Arm, Event::Tick { .. } | Event::End) | (RampIn | Profile | RampOut, Event::Armed) => {
                (self, None)
            }
            (RampIn | Profile | RampOut, Event::End) => (Done, Some("profile done")),
            (RampIn | Profile, Event::Tick { t_s, duration_s }) if t_s >= duration_s - RAMP_S => {
                (RampOut, Some("ramping out"))
            }
            (RampIn, Event::Tick { t_s, .. }) if t_s > RAMP_S => (Profile, Some("ramped in")),
            (RampIn | Profile | RampOut, Event::Tick { .. }) => (self, None),
        }
    }

    /// Whether the tick is measured (the rms speed, damping, force–velocity and power).
    pub fn measures(self) -> bool {
        self == Phase::Profile
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(t_s: f64) -> Event {
        Event::Tick {
            t_s,
            duration_s: 3.0,
        }
    }

    /// A 3 s run goes through the phases at the ramps' edges (0.5 s each) and ends after its
    /// 3000th tick.
    #[test]
    fn a_run_walks_the_phases_at_the_ramp_edges() {
        let mut p = Phase::Arm;
        let mut seen = vec![p];
        p = p.next(tick(0.0)).0;
        assert_eq!(
            p,
            Phase::Arm,
            "arming waits for the firmware, not the clock"
        );
        p = p.next(Event::Armed).0;
        seen.push(p);
        for k in 0..=3000u32 {
            let e = if k == 3000 {
                Event::End
            } else {
                tick(f64::from(k) * 1e-3)
            };
            let (q, why) = p.next(e);
            if q != p {
                assert!(why.is_some());
                seen.push(q);
                match q {
                    Phase::Profile => assert_eq!(k, 501),
                    Phase::RampOut => assert_eq!(k, 2500),
                    Phase::Done => assert_eq!(k, 3000),
                    _ => {}
                }
            }
            p = q;
        }
        assert_eq!(
            seen,
            [
                Phase::Arm,
                Phase::RampIn,
                Phase::Profile,
                Phase::RampOut,
                Phase::Done
            ]
        );
        assert!(Phase::Profile.measures() && !Phase::RampIn.measures());
    }

    /// A lost feedback or a limit holds the rig from any running phase, arming included; a stop
    /// ends it; nothing leaves Hold or Done.
    #[test]
    fn faults_hold_and_the_ends_are_final() {
        for p in [Phase::Arm, Phase::RampIn, Phase::Profile, Phase::RampOut] {
            assert_eq!(p.next(Event::FeedbackLost).0, Phase::Hold);
            assert_eq!(p.next(Event::LimitBroken).0, Phase::Hold);
            assert_eq!(p.next(Event::Stop).0, Phase::Done);
        }
        for end in [Phase::Hold, Phase::Done] {
            for e in [
                Event::Armed,
                Event::Stop,
                Event::FeedbackLost,
                Event::End,
                tick(1.0),
            ] {
                assert_eq!(end.next(e), (end, None));
            }
        }
    }
}
