//! Fail-safe events from what is on the bus: an event is the damper going to short circuit on
//! all phases because of a fault (the firmware in Fault, or the stage shorting on its own with no
//! valid LOAD_COMMAND in time), timed from the fault's onset (an injection's, else the first
//! sign of it) and named by the faults the firmware reports, so that every transport gives the
//! same events. Fixed memory: nothing allocates when a fault comes.

use crate::devices::inject::FaultKind;
use crate::devices::stage::PowerStage;
use crate::summary::FailsafeEvent;
use firmware::protocol::{FwStatus, WireState};
use firmware::Faults;
use models::PhaseLoads;

/// Fail-safe events a run keeps (later ones are counted, not kept).
const MAX_EVENTS: usize = 256;

/// What is known of an event's fault when it happens.
#[derive(Debug, Clone, Copy, PartialEq)]
enum EventFault {
    /// The firmware's latched faults.
    Faults(Faults),
    /// The stage shorted on its own (no valid LOAD_COMMAND in time).
    StageTimeout,
    /// Not yet reported: named by the next FW_STATUS in Fault, else by the injection.
    Pending,
}

/// A fail-safe event as recorded in the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RawEvent {
    t_us: u64,
    fault: EventFault,
    latency_us: u64,
}

/// The run's fail-safe events as they happen.
#[derive(Debug, Clone)]
pub(super) struct FailsafeDetector {
    /// In a short circuit for a fault now.
    in_episode: bool,
    /// When the first sign of the present fault was seen.
    fault_seen_us: Option<u64>,
    /// The event still waiting for its fault's name, and the injection that may name it.
    unnamed_event: Option<(usize, Option<FaultKind>)>,
    events: heapless::Vec<RawEvent, MAX_EVENTS>,
    overflow: u64,
}

impl FailsafeDetector {
    /// No event yet.
    pub(super) fn new() -> Self {
        Self {
            in_episode: false,
            fault_seen_us: None,
            unnamed_event: None,
            events: heapless::Vec::new(),
            overflow: 0,
        }
    }

    /// A FW_STATUS in Fault names the event still waiting for a name.
    pub(super) fn on_status(&mut self, s: &FwStatus) {
        let faults = Faults::from_bits(s.faults).faults_only();
        if let Some((index, _)) = self.unnamed_event {
            if s.state == WireState::Fault && !faults.is_empty() {
                if let Some(e) = self.events.get_mut(index) {
                    e.fault = EventFault::Faults(faults);
                }
                self.unnamed_event = None;
            }
        }
    }

    /// One tick at `now_us` with the stage's state and the loads it applies: an event starts
    /// when a fault has every phase shorted (its onset: the oldest pending injection's, else
    /// when the fault was first seen), and ends when the fault clears.
    pub(super) fn observe(
        &mut self,
        now_us: u64,
        tick_us: u64,
        stage: &PowerStage,
        loads: &PhaseLoads,
        last_status: Option<&FwStatus>,
        pending_onsets: &mut Vec<(u64, FaultKind)>,
    ) {
        let stage_short = stage.hardware_short() && stage.ever_commanded();
        let fw_fault = stage.applied_state() == WireState::Fault;
        if (fw_fault || stage.pending_state() == WireState::Fault || stage_short)
            && self.fault_seen_us.is_none()
        {
            self.fault_seen_us = Some(if stage_short && !fw_fault {
                stage
                    .last_valid_command_us()
                    .map_or(now_us, |t| t + tick_us)
            } else {
                now_us
            });
        }
        let faulted = stage_short || fw_fault;
        let all_short = loads.resistance_ohm.iter().all(|r| *r == 0.0);
        if !self.in_episode && faulted && all_short {
            let (onset_us, kind) = if pending_onsets.is_empty() {
                (self.fault_seen_us.unwrap_or(now_us), None)
            } else {
                let (t, k) = pending_onsets.remove(0);
                (t, Some(k))
            };
            let reported = last_status
                .filter(|s| s.state == WireState::Fault)
                .map(|s| Faults::from_bits(s.faults).faults_only())
                .filter(|f| !f.is_empty());
            let fault = match (reported, fw_fault, stage_short) {
                (Some(f), true, _) => EventFault::Faults(f),
                (_, false, true) => EventFault::StageTimeout,
                _ => {
                    self.unnamed_event = Some((self.events.len(), kind));
                    EventFault::Pending
                }
            };
            let event = RawEvent {
                t_us: now_us,
                fault,
                latency_us: now_us.saturating_sub(onset_us),
            };
            if self.events.push(event).is_err() {
                self.overflow += 1;
            }
            self.in_episode = true;
        } else if self.in_episode && !faulted {
            self.in_episode = false;
            self.fault_seen_us = None;
        }
    }

    /// The events named for the summary (an event no FW_STATUS named takes its injection's
    /// name); those not kept are counted in a last entry at `end_s`.
    pub(super) fn events(&self, end_s: f64) -> Vec<FailsafeEvent> {
        let pending_kind = self.unnamed_event.map(|(_, kind)| kind);
        let mut out: Vec<FailsafeEvent> = self
            .events
            .iter()
            .map(|e| FailsafeEvent {
                t_s: e.t_us as f64 * 1e-6,
                fault: match e.fault {
                    EventFault::Faults(f) => f.faults_only().to_string(),
                    EventFault::StageTimeout => "stage_timeout".to_string(),
                    EventFault::Pending => pending_kind
                        .flatten()
                        .map_or("unknown", FaultKind::name)
                        .to_string(),
                },
                latency_ms: e.latency_us as f64 * 1e-3,
            })
            .collect();
        if self.overflow > 0 {
            out.push(FailsafeEvent {
                t_s: end_s,
                fault: format!("{} more events not kept", self.overflow),
                latency_ms: 0.0,
            });
        }
        out
    }
}
