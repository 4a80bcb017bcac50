//! `recd rig-sim`: a simulated rig + REC damper + power stage on the bench's buses (damper bus:
//! STAGE_STATUS, PHASE_VOLTAGE, PHASE_CURRENT out, LOAD_COMMAND in; rig bus: RIG_SETPOINT in,
//! RIG_FEEDBACK out), so that `rig-sim` + `firmware` + `bench` run the whole bench path over
//! vcan, in real time or on the bench's simulation clock (SIM_CLOCK relayed to the firmware).

use super::bench::open_buses;
use crate::bus::{BusEvent, CanBus};
use crate::closed_loop::sim_clock_frame;
use crate::devices::stage::PowerStage;
use crate::error::HostError;
use crate::params::RunParams;
use firmware::protocol::{decode, encode, AliveCounter, Kind, Message, RigFeedback};
use firmware::{Corner, Frame};
use models::rig::KinematicRig;
use models::{PhaseLoads, PlantSample};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// `recd rig-sim`: checks the arguments and serves rigs until stopped.
pub fn command(args: &crate::spec::RigSimSpec) -> Result<crate::render::Output, HostError> {
    use crate::spec::check::ms;
    args.check()?;
    rig_sim(&RigSimOptions {
        bus: args.bus.clone(),
        rig_bus: args.rig_bus.clone(),
        corner: args.corner,
        params: RunParams::load(args.params.as_deref())?,
        command_wait: ms(args.command_wait_ms),
        host_lost: ms(args.host_lost_ms),
    })
    .map(crate::render::Output::text)
}

/// Own-clock tick of the simulated rig without setpoints: below the firmware's 5 ms sensor
/// timeout, above the jitter of a loaded machine.
pub const OWN_TICK: Duration = Duration::from_millis(3);

/// How long the simulated rig waits, after a first setpoint, for the SIM_CLOCK of a lockstep
/// bench before it takes the bench for a real-time one (which sends its next setpoint 1 ms
/// later: that decides it sooner). Long against a stall of the bench between its two frames.
pub const DECIDE: Duration = Duration::from_millis(500);

/// What `recd rig-sim` runs.
#[derive(Debug, Clone)]
pub struct RigSimOptions {
    /// The damper's bus (the simulated stage and the firmware).
    pub bus: String,
    /// The rig's bus (None: the damper's).
    pub rig_bus: Option<String>,
    /// Corner.
    pub corner: Corner,
    /// Damper and stage parameters.
    pub params: RunParams,
    /// Lockstep: the longest the stage waits (wall time) for the firmware's LOAD_COMMAND.
    pub command_wait: Duration,
    /// Lockstep: a bench that sends no SIM_CLOCK for this long (wall time) is gone.
    pub host_lost: Duration,
}

/// The simulated rig, damper and stage between their buses.
struct RigSim {
    damper: CanBus,
    rig: Option<CanBus>,
    corner: Corner,
    stage: PowerStage,
    kin: KinematicRig,
    /// Where the actuator is (the last setpoint reached), m.
    z_m: f64,
    /// The damper's state at the end of the last rig tick (what the stage samples next, lockstep).
    sample: PlantSample,
    /// The setpoint of the tick under way.
    setpoint_m: Option<f64>,
    ctr_fb: AliveCounter,
    ctr_clock: AliveCounter,
    ticks: u64,
    /// Lockstep: consecutive ticks whose LOAD_COMMAND did not come within the wait.
    misses_in_row: u32,
    /// Lockstep: the time of the last clock, µs.
    last_clock_us: Option<u64>,
    params: RunParams,
}

/// How `rig-sim` is being driven.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RigClock {
    /// No bench yet (or the last lockstep bench ended): no tick.
    Idle,
    /// A first RIG_SETPOINT came, no SIM_CLOCK yet: lockstep if one follows, else real time.
    Deciding {
        /// When the setpoint came.
        since: Instant,
    },
    /// A real-time bench: one rig tick per RIG_SETPOINT, own ticks after [`OWN_TICK`] without.
    Setpoints {
        /// When the last rig tick ran.
        last: Instant,
    },
    /// A lockstep bench: one rig tick per SIM_CLOCK on the rig bus, at its time.
    Simulation {
        /// When the last clock came.
        last: Instant,
    },
}

/// Runs `recd rig-sim` until SIGINT/SIGTERM: the rig follows RIG_SETPOINT, the REC damper on it
/// is loaded by the simulated power stage, which talks to the firmware on the damper bus.
///
/// **Real time** (a bench without SIM_CLOCK, as a real rig): the simulated rig is
/// setpoint-synchronous, as the firmware is sample-synchronous: each RIG_SETPOINT is one 1 ms rig
/// tick (the actuator moves from the previous setpoint to this one), so the simulated physics
/// does not depend on the delivery jitter of the frames. Without setpoints for [`OWN_TICK`] it
/// ticks on its own clock, holding its position, so the stage keeps sampling within the
/// firmware's sensor timeout (and shorts by itself if the firmware goes quiet). The stage takes
/// the LOAD_COMMANDs that have arrived, as a real stage does.
///
/// **Lockstep** (`recd bench --lockstep`: a SIM_CLOCK after each RIG_SETPOINT on the rig bus):
/// the rig ticks at the clock's time, and its stage runs the closed loop's order
/// ([`crate::closed_loop`]): it samples the damper at `t_k` and sends STAGE_STATUS, PHASE_VOLTAGE,
/// PHASE_CURRENT and the clock (relayed to the firmware, which steps on it), waits for the
/// tick's LOAD_COMMAND (up to `command_wait`; after three misses it stops waiting until one comes),
/// applies the previous command over `[t_k, t_k+1]` (or short circuit after the stage's timeout,
/// in simulation time), integrates, and answers RIG_FEEDBACK. Nothing then depends on how fast
/// the processes run. The bench's end of simulation is relayed to the firmware.
pub fn rig_sim(o: &RigSimOptions) -> Result<String, HostError> {
    let (damper, rig) = open_buses(&o.bus, o.rig_bus.as_deref())?;
    let stop = crate::realtime::runner::stop_on_signals()?;
    let mut sim = RigSim::new(o, damper, rig);
    let mut clock = RigClock::Idle;
    eprintln!(
        "recd rig-sim: damper bus {}, rig bus {}: ready",
        o.bus,
        o.rig_bus.as_deref().unwrap_or(&o.bus)
    );
    while !stop.load(Ordering::Relaxed) {
        let message = sim.receive(clock)?;
        clock = sim.step(clock, message, o)?;
    }
    Ok(format!("recd rig-sim: {} rig ticks\n", sim.ticks))
}

impl RigSim {
    /// A rig at rest on the given buses.
    fn new(o: &RigSimOptions, damper: CanBus, rig: Option<CanBus>) -> Self {
        Self {
            damper,
            rig,
            corner: o.corner,
            stage: PowerStage::new(o.params.stage_params(), o.corner),
            kin: KinematicRig::new(o.params.models.rec, 4),
            z_m: 0.0,
            sample: PlantSample::default(),
            setpoint_m: None,
            ctr_fb: AliveCounter::default(),
            ctr_clock: AliveCounter::default(),
            ticks: 0,
            misses_in_row: 0,
            last_clock_us: None,
            params: o.params,
        }
    }

    /// Waits (at most 1 ms at a time, to notice a signal) for the rig bus and returns what came
    /// there, after taking in the damper bus; a rig sharing the damper's bus hands its
    /// LOAD_COMMANDs to the stage here.
    fn receive(&mut self, clock: RigClock) -> Result<Option<Message>, HostError> {
        let spin = if matches!(clock, RigClock::Simulation { .. }) {
            crate::bus::LOCKSTEP_SPIN
        } else {
            Duration::ZERO
        };
        self.damper.set_spin(spin);
        if let Some(r) = &mut self.rig {
            r.set_spin(spin);
        }
        let wait = match clock {
            RigClock::Setpoints { last } => (last + OWN_TICK)
                .saturating_duration_since(Instant::now())
                .min(Duration::from_millis(1)),
            _ => Duration::from_millis(1),
        };
        let event = self.rig.as_mut().unwrap_or(&mut self.damper).recv(wait)?;
        if self.rig.is_some() {
            self.take_damper_frames()?;
        }
        let frame = match event {
            Some(BusEvent::Frame { frame, .. }) => Some(frame),
            _ => None,
        };
        if let (None, Some(f)) = (&self.rig, &frame) {
            let now_us = self.ticks * 1000;
            self.stage_frame(f, now_us);
        }
        Ok(frame
            .and_then(|f| decode(&f, self.corner).ok())
            .map(|d| d.message))
    }

    /// The rig's clock after `message` (or none) in `clock`: one `match` on the two, ticking the
    /// rig where the clock says so.
    fn step(
        &mut self,
        clock: RigClock,
        message: Option<Message>,
        o: &RigSimOptions,
    ) -> Result<RigClock, HostError> {
        let lockstep = matches!(clock, RigClock::Simulation { .. });
        let setpoints = || RigClock::Setpoints {
            last: Instant::now(),
        };
        Ok(match (clock, message) {
            (_, Some(Message::SimClock(c))) if c.end => {
                if lockstep {
                    let end = sim_clock_frame(o.corner, &mut self.ctr_clock, c.time_us, true);
                    self.damper.send(&end)?;
                }
                RigClock::Idle
            }
            (_, Some(Message::SimClock(c))) => {
                // A new lockstep run starts from rest with a fresh stage, as a power cycle does,
                // so that it does not depend on what ran before.
                let new_run = !lockstep || self.last_clock_us.is_some_and(|t| c.time_us < t);
                if new_run {
                    self.power_cycle();
                }
                self.lockstep_tick(c.time_us, o.command_wait)?;
                RigClock::Simulation {
                    last: Instant::now(),
                }
            }
            (RigClock::Simulation { .. }, Some(Message::RigSetpoint(sp))) => {
                self.setpoint_m = Some(f64::from(sp.displacement_m()));
                clock
            }
            (RigClock::Simulation { last }, _) if last.elapsed() > o.host_lost => {
                tracing::warn!(
                    "no SIM_CLOCK from the bench for {:.1} s: lockstep ended",
                    o.host_lost.as_secs_f64()
                );
                RigClock::Idle
            }
            (RigClock::Simulation { .. }, _) => clock,
            // The first setpoint: a lockstep bench follows it with its clock at once, a real-time
            // bench with the next setpoint a tick later.
            (RigClock::Idle, Some(Message::RigSetpoint(sp))) => {
                self.setpoint_m = Some(f64::from(sp.displacement_m()));
                RigClock::Deciding {
                    since: Instant::now(),
                }
            }
            (_, Some(Message::RigSetpoint(sp))) => {
                self.setpoint_m = Some(f64::from(sp.displacement_m()));
                self.realtime_tick()?;
                setpoints()
            }
            (RigClock::Setpoints { last: since }, _) if since.elapsed() >= OWN_TICK => {
                self.realtime_tick()?;
                setpoints()
            }
            (RigClock::Deciding { since }, _) if since.elapsed() >= DECIDE => {
                self.realtime_tick()?;
                setpoints()
            }
            _ => clock,
        })
    }
}

impl RigSim {
    /// The rig at rest with a fresh stage and damper (the setpoint under way kept).
    fn power_cycle(&mut self) {
        self.stage = PowerStage::new(self.params.stage_params(), self.corner);
        self.kin = KinematicRig::new(self.params.models.rec, 4);
        self.z_m = 0.0;
        self.sample = PlantSample::default();
        self.ctr_fb = AliveCounter::default();
        self.ctr_clock = AliveCounter::default();
        self.misses_in_row = 0;
        self.last_clock_us = None;
    }

    /// A frame from the damper bus: a LOAD_COMMAND goes to the stage (true if it was one).
    fn stage_frame(&mut self, f: &Frame, now_us: u64) -> bool {
        if Kind::from_id(f.id, self.corner) == Some(Kind::LoadCommand) {
            self.stage.on_frame(now_us, f);
            true
        } else {
            false
        }
    }

    /// Takes what has arrived on the damper bus (a rig bus of its own: the damper's is apart).
    fn take_damper_frames(&mut self) -> Result<(), HostError> {
        let now_us = self.ticks * 1000;
        while let Some(ev) = self.damper.recv(Duration::ZERO)? {
            if let BusEvent::Frame { frame, .. } = ev {
                self.stage_frame(&frame, now_us);
            }
        }
        Ok(())
    }

    /// Moves the actuator from where it is to this tick's setpoint over `[t0, t0 + 1 ms]` with
    /// the stage's loads, and answers RIG_FEEDBACK.
    fn integrate(&mut self, now_us: u64) -> Result<(), HostError> {
        let loads: PhaseLoads = self.stage.loads_for_interval(now_us);
        let (z0, z1) = (self.z_m, self.setpoint_m.take().unwrap_or(self.z_m));
        let v = (z1 - z0) / 1e-3;
        let t0 = now_us as f64 * 1e-6;
        let s = self.kin.step(
            t0,
            1e-3,
            |t| (z0 + (z1 - z0) * ((t - t0) / 1e-3).clamp(0.0, 1.0), v),
            &loads,
        );
        self.z_m = z1;
        self.sample = s.plant_sample();
        let fb = Message::RigFeedback(RigFeedback::from_si(
            s.force_n as f32,
            s.piston_position_m as f32,
        ));
        self.rig.as_ref().unwrap_or(&self.damper).send(&encode(
            &fb,
            self.corner,
            self.ctr_fb.advance(),
        ))?;
        self.ticks += 1;
        Ok(())
    }

    /// A real-time rig tick (its own time base: one tick a setpoint): integrate with the command
    /// the stage holds, then sample the new state.
    fn realtime_tick(&mut self) -> Result<(), HostError> {
        let now_us = self.ticks * 1000;
        self.integrate(now_us)?;
        for f in self.stage.sense(now_us, &self.sample) {
            self.damper.send(&f)?;
        }
        self.stage.end_tick(1e-3, &self.sample);
        Ok(())
    }

    /// A lockstep rig tick at the bench's simulation time `now_us` (see [`rig_sim`]).
    fn lockstep_tick(&mut self, now_us: u64, wait: Duration) -> Result<(), HostError> {
        self.last_clock_us = Some(now_us);
        for f in self.stage.sense(now_us, &self.sample) {
            self.damper.send(&f)?;
        }
        let clock = sim_clock_frame(self.corner, &mut self.ctr_clock, now_us, false);
        self.damper.send(&clock)?;
        let wait = if self.misses_in_row >= 3 {
            Duration::ZERO
        } else {
            wait
        };
        let until = Instant::now() + wait;
        let mut got = false;
        while !got {
            let left = until.saturating_duration_since(Instant::now());
            match self.damper.recv(left)? {
                Some(BusEvent::Frame { frame, .. }) => got = self.stage_frame(&frame, now_us),
                Some(_) => {}
                None => break,
            }
        }
        self.misses_in_row = if got {
            0
        } else {
            self.misses_in_row.saturating_add(1)
        };
        self.integrate(now_us)?;
        self.stage.end_tick(1e-3, &self.sample);
        Ok(())
    }
}
