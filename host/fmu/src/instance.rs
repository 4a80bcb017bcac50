//! One FMU instance without any pointer: its co-simulation state machine (FMI 2.0's; FMI 3.0's
//! without event mode is the same), its
//! parameters, inputs and the closed loop inside (the REC damper alone, the power stage and the
//! firmware core over the loopback bus, on the simulation clock, as `recd sim` runs them).
//! [`crate::ffi`] turns the importer's calls into these methods and their errors into the
//! standard's statuses and logger messages.

use crate::variables::{self, Causality, Role, Type, CONTROLLERS};
use recd_engine::closed_loop::{
    ClosedLoop, ClosedLoopConfig, Controller, DamperAlone, LoopPlant, StrokeInput,
};
use recd_engine::devices::inject::{FaultKind, Injection};
use recd_engine::params::RunParams;
use std::collections::BTreeMap;

/// The tick, s: a communication step is a whole number of these.
pub const TICK_S: f64 = 1e-3;

/// Why a call was refused (logged through the importer's logger, with `fmi2Error`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuError {
    /// No variable has this value reference, or not of this type.
    #[error("value reference {vr} is not a {ty:?} variable of this FMU")]
    UnknownVariable {
        /// The value reference.
        vr: u32,
        /// The type asked for.
        ty: Type,
    },
    /// The FMU has no variable of this type at all (Boolean, String, …).
    #[error("value reference {vr}: this FMU has no {ty} variable")]
    NoSuchType {
        /// The value reference.
        vr: u32,
        /// The type asked for.
        ty: &'static str,
    },
    /// The variable cannot be set now (an output, or a parameter after initialization).
    #[error("`{name}` cannot be set {when}")]
    NotSettable {
        /// The variable.
        name: String,
        /// When it was tried.
        when: &'static str,
    },
    /// A value out of the variable's range, or not a number.
    #[error("`{name}` = {value}: {why}")]
    BadValue {
        /// The variable.
        name: String,
        /// The value.
        value: f64,
        /// What is wrong with it.
        why: String,
    },
    /// The parameters do not make a valid damper (the `recd sim --params` reader's message).
    #[error("parameters: {0}")]
    Parameters(String),
    /// A call not allowed in the instance's state.
    #[error("{call} is not allowed in state {state:?}")]
    WrongState {
        /// The call.
        call: &'static str,
        /// The state.
        state: Phase,
    },
    /// A communication step that is not a positive whole number of 1 ms ticks, or that does not
    /// start where the last one ended.
    #[error("step of {h_s} s from t = {t_s} s: {why}")]
    BadStep {
        /// Its start.
        t_s: f64,
        /// Its size.
        h_s: f64,
        /// What is wrong with it.
        why: String,
    },
    /// The closed loop failed (it runs on the in-process loopback bus: this is a bug).
    #[error("the closed loop failed: {0}")]
    Loop(String),
}

/// The co-simulation states (FMI 2.0 §4.2.4; FMI 3.0's Step Mode is `StepComplete`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// After fmi2Instantiate or fmi2Reset: parameters and inputs may be set.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    Initialization,
    /// Stepping.
    StepComplete,
    /// After fmi2Terminate.
    Terminated,
    /// After an error: only reading, fmi2Reset and fmi2FreeInstance are allowed.
    Error,
}

/// One instance.
pub struct Instance {
    phase: Phase,
    /// Real values set (inputs and parameters), by value reference.
    reals: BTreeMap<u32, f64>,
    /// Integer values set, by value reference.
    integers: BTreeMap<u32, i32>,
    input: StrokeInput,
    start_time_s: f64,
    /// Ticks done since the start.
    ticks: u64,
    lp: Option<Box<ClosedLoop<DamperAlone>>>,
}

impl Default for Instance {
    fn default() -> Self {
        Self::new()
    }
}

impl Instance {
    /// A new instance, every variable at its start value.
    pub fn new() -> Self {
        let mut i = Self {
            phase: Phase::Instantiated,
            reals: BTreeMap::new(),
            integers: BTreeMap::new(),
            input: StrokeInput::default(),
            start_time_s: 0.0,
            ticks: 0,
            lp: None,
        };
        i.reset();
        i
    }

    /// Back to the start values (fmi2Reset).
    pub fn reset(&mut self) {
        self.phase = Phase::Instantiated;
        self.reals.clear();
        self.integers.clear();
        for v in variables::all() {
            if let Some(start) = v.start {
                match v.ty {
                    Type::Real => {
                        self.reals.insert(v.vr, start);
                    }
                    Type::Integer => {
                        self.integers.insert(v.vr, start as i32);
                    }
                }
            }
        }
        self.input = StrokeInput::default();
        self.start_time_s = 0.0;
        self.ticks = 0;
        self.lp = None;
    }

    /// The state.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Marks the instance as failed (after an error the importer must reset or free it).
    pub fn fail(&mut self) {
        self.phase = Phase::Error;
    }

    fn expect(&self, call: &'static str, allowed: &[Phase]) -> Result<(), FmuError> {
        if allowed.contains(&self.phase) {
            Ok(())
        } else {
            Err(FmuError::WrongState {
                call,
                state: self.phase,
            })
        }
    }

    /// fmi2SetupExperiment: the start time (a tolerance and a stop time are not needed: the
    /// loop is fixed-step and runs until the importer stops).
    pub fn setup_experiment(&mut self, start_time_s: f64) -> Result<(), FmuError> {
        self.expect("fmi2SetupExperiment", &[Phase::Instantiated])?;
        if !start_time_s.is_finite() {
            return Err(FmuError::BadStep {
                t_s: start_time_s,
                h_s: 0.0,
                why: "the start time is not a finite number".into(),
            });
        }
        self.start_time_s = start_time_s;
        Ok(())
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization(&mut self) -> Result<(), FmuError> {
        self.expect("fmi2EnterInitializationMode", &[Phase::Instantiated])?;
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// fmi2ExitInitializationMode: the parameters are read (and refused here when they do not
    /// make a valid damper) and the closed loop is built.
    pub fn exit_initialization(&mut self) -> Result<(), FmuError> {
        self.expect("fmi2ExitInitializationMode", &[Phase::Initialization])?;
        let cfg = self.loop_config()?;
        let plant = DamperAlone::new(cfg.params.models.rec, TICK_S, u64::MAX);
        let lp = ClosedLoop::with_plant(cfg, plant).map_err(|e| FmuError::Loop(e.to_string()))?;
        self.lp = Some(Box::new(lp));
        self.phase = Phase::StepComplete;
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), FmuError> {
        self.expect("fmi2Terminate", &[Phase::StepComplete, Phase::Error])?;
        self.phase = Phase::Terminated;
        Ok(())
    }

    fn loop_config(&self) -> Result<ClosedLoopConfig, FmuError> {
        let controller = match self.integers.get(&100).copied().unwrap_or(1) {
            1 => Controller::Comfort,
            2 => Controller::Harvest,
            3 => Controller::Blend(self.reals.get(&101).copied().unwrap_or(0.5)),
            _ => Controller::Skyhook,
        };
        let mut cfg = ClosedLoopConfig::loopback(models::RoadClass::C, 0.0, 0.0, 1, controller);
        cfg.params = self.params()?;
        for v in variables::all() {
            if let Role::FaultOnset(kind) = v.role {
                let at_s = self.reals.get(&v.vr).copied().unwrap_or(-1.0) - self.start_time_s;
                if at_s >= 0.0 {
                    cfg.injections.push(Injection { kind, at_s });
                }
            }
        }
        Ok(cfg)
    }

    /// The parameter document of the values set, read as `recd sim --params` reads a file.
    fn params(&self) -> Result<RunParams, FmuError> {
        let mut doc = toml::Table::new();
        for v in variables::all() {
            let Role::Param(section, key) = v.role else {
                continue;
            };
            let value = match v.ty {
                Type::Real => toml::Value::Float(self.reals.get(&v.vr).copied().unwrap_or(0.0)),
                Type::Integer => {
                    toml::Value::Integer(i64::from(self.integers.get(&v.vr).copied().unwrap_or(0)))
                }
            };
            if let Some(t) = doc
                .entry(section)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
            {
                t.insert(key.into(), value);
            }
        }
        let text = toml::to_string(&doc).map_err(|e| FmuError::Parameters(e.to_string()))?;
        RunParams::from_toml(std::path::Path::new("the FMU's parameters"), &text)
            .map_err(|e| FmuError::Parameters(e.to_string()))
    }

    fn settable(&self, vr: u32, ty: Type) -> Result<&'static variables::Variable, FmuError> {
        let v = variables::by_vr(vr)
            .filter(|v| v.ty == ty)
            .ok_or(FmuError::UnknownVariable { vr, ty })?;
        let when = match (v.causality, self.phase) {
            (Causality::Output, _) => Some("at all: it is an output"),
            (Causality::Independent, _) => Some("at all: it is the simulation time"),
            (_, Phase::Error | Phase::Terminated) => Some("after an error or fmi2Terminate"),
            (Causality::Parameter, Phase::StepComplete) => {
                Some("after initialization: it is a fixed parameter")
            }
            _ => None,
        };
        match when {
            Some(when) => Err(FmuError::NotSettable {
                name: v.name.clone(),
                when,
            }),
            None => Ok(v),
        }
    }

    /// fmi2SetReal of one variable. A non-finite input is refused, and the firmware is told
    /// that its sensors read nonsense (a saturated sensor): it fails safe to short circuit.
    pub fn set_real(&mut self, vr: u32, value: f64) -> Result<(), FmuError> {
        let v = self.settable(vr, Type::Real)?;
        let bad = |why: &str| FmuError::BadValue {
            name: v.name.clone(),
            value,
            why: why.into(),
        };
        if !value.is_finite() {
            if v.causality == Causality::Input {
                if let Some(lp) = &mut self.lp {
                    lp.inject(FaultKind::Saturated);
                }
            }
            return Err(bad("not a finite number"));
        }
        if v.min.is_some_and(|m| value < m) || v.max.is_some_and(|m| value > m) {
            return Err(bad(&format!(
                "outside {}..{}",
                v.min.unwrap_or(f64::NEG_INFINITY),
                v.max.unwrap_or(f64::INFINITY)
            )));
        }
        match v.role {
            Role::PistonVelocity => self.input.piston_velocity_mps = value,
            Role::PistonPosition => self.input.piston_position_m = value,
            Role::BodyVelocity => self.input.body_velocity_mps = value,
            _ => {}
        }
        self.reals.insert(vr, value);
        Ok(())
    }

    /// fmi2SetInteger of one variable.
    pub fn set_integer(&mut self, vr: u32, value: i32) -> Result<(), FmuError> {
        let v = self.settable(vr, Type::Integer)?;
        let f = f64::from(value);
        let negative_count = matches!(v.role, Role::Param(..)) && value < 0;
        if v.min.is_some_and(|m| f < m) || v.max.is_some_and(|m| f > m) || negative_count {
            let why = if v.role == Role::Controller {
                let names: Vec<String> = CONTROLLERS
                    .iter()
                    .map(|(n, name)| format!("{n} {name}"))
                    .collect();
                format!("not a controller ({})", names.join(", "))
            } else {
                "out of range".into()
            };
            return Err(FmuError::BadValue {
                name: v.name.clone(),
                value: f,
                why,
            });
        }
        self.integers.insert(vr, value);
        Ok(())
    }

    /// fmi2GetReal of one variable.
    pub fn get_real(&self, vr: u32) -> Result<f64, FmuError> {
        let v = variables::by_vr(vr)
            .filter(|v| v.ty == Type::Real)
            .ok_or(FmuError::UnknownVariable { vr, ty: Type::Real })?;
        if v.role == Role::Time {
            return Ok(self.start_time_s + self.ticks as f64 * TICK_S);
        }
        let Some(lp) = &self.lp else {
            // Before the loop exists the damper is at rest: outputs 0, the loads shorted.
            return Ok(match v.role {
                Role::LoadResistance(_) => 0.0,
                _ => self.reals.get(&vr).copied().unwrap_or(0.0),
            });
        };
        let s = lp.plant().last_sample();
        Ok(match v.role {
            Role::Force => s.damper_force_n,
            Role::PhaseVoltage(p) => s.terminal_voltage_v[p],
            Role::PhaseCurrent(p) => s.current_a[p],
            Role::LoadResistance(p) => lp.applied_loads().resistance_ohm[p],
            Role::HarvestedPower => s.load_power_w,
            Role::DissipatedPower => s.coil_loss_w + s.iron_loss_w,
            _ => self.reals.get(&vr).copied().unwrap_or(0.0),
        })
    }

    /// fmi2GetInteger of one variable.
    pub fn get_integer(&self, vr: u32) -> Result<i32, FmuError> {
        let v = variables::by_vr(vr)
            .filter(|v| v.ty == Type::Integer)
            .ok_or(FmuError::UnknownVariable {
                vr,
                ty: Type::Integer,
            })?;
        let lp = self.lp.as_deref();
        Ok(match v.role {
            Role::FirmwareState => lp.map_or(0, |lp| lp.stage().applied_state() as i32),
            Role::FaultFlags => lp
                .and_then(|lp| lp.firmware())
                .map_or(0, |fw| i32::from(fw.faults().bits())),
            _ => self.integers.get(&vr).copied().unwrap_or(0),
        })
    }

    /// fmi2DoStep: the ticks of `[t, t + h]`, with the inputs held.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), FmuError> {
        self.expect("fmi2DoStep", &[Phase::StepComplete])?;
        let bad = |why: String| FmuError::BadStep { t_s, h_s, why };
        let ticks = (h_s / TICK_S).round();
        if !(h_s.is_finite() && h_s > 0.0) || ticks < 1.0 {
            return Err(bad("the step must be at least 1 ms".into()));
        }
        // As long as `recd sim --duration` may be: a step is run tick by tick within the call.
        recd_engine::spec::check::duration_s(h_s).map_err(&bad)?;
        if (ticks * TICK_S - h_s).abs() > 1e-9 * h_s.max(1.0) {
            return Err(bad(
                "not a whole number of 1 ms ticks (the firmware ticks every 1 ms)".into(),
            ));
        }
        let now_s = self.start_time_s + self.ticks as f64 * TICK_S;
        if (t_s - now_s).abs() > 1e-9 * now_s.abs().max(1.0) {
            return Err(bad(format!("the FMU is at t = {now_s} s")));
        }
        let Some(lp) = self.lp.as_deref_mut() else {
            return Err(FmuError::Loop("no loop after initialization".into()));
        };
        lp.plant_mut().set_input(self.input);
        for _ in 0..ticks as u64 {
            lp.tick().map_err(|e| FmuError::Loop(e.to_string()))?;
        }
        self.ticks += ticks as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn running() -> Instance {
        running_with(1)
    }

    fn running_with(controller: i32) -> Instance {
        let mut i = Instance::new();
        i.set_integer(100, controller).expect("controller");
        i.setup_experiment(0.0).expect("setup");
        i.enter_initialization().expect("enter");
        i.exit_initialization().expect("exit");
        i
    }

    #[test]
    fn a_step_that_is_not_whole_ticks_is_refused() {
        let mut i = running();
        let e = i.do_step(0.0, 1.5e-3).expect_err("1.5 ms");
        assert!(e.to_string().contains("whole number of 1 ms ticks"), "{e}");
        i.do_step(0.0, 2e-3).expect("2 ms");
        let e = i.do_step(1e-3, 1e-3).expect_err("behind");
        assert!(e.to_string().contains("at t = 0.002 s"), "{e}");
    }

    #[test]
    fn bad_parameters_are_refused_naming_the_key() {
        let mut i = Instance::new();
        let vr = variables::all()
            .iter()
            .find(|v| v.name == "rec.inductance_h")
            .map(|v| v.vr)
            .expect("inductance");
        i.set_real(vr, -1.0)
            .expect("set (checked at initialization)");
        i.enter_initialization().expect("enter");
        let e = i.exit_initialization().expect_err("negative inductance");
        assert!(e.to_string().contains("inductance"), "{e}");
        let e = i.set_integer(100, 7).expect_err("no controller 7");
        assert!(e.to_string().contains("not a controller"), "{e}");
    }

    /// Parameters from another machine's model: every parameter at extreme values (zero,
    /// negative, the smallest and largest doubles, the largest Int32) is refused with a reason
    /// or runs; nothing panics, and a step too long to run is refused before it starts.
    #[test]
    fn hostile_parameters_are_refused_or_run_and_never_panic() {
        let reals = [0.0, -1.0, 1e-300, 1e300, f64::MAX];
        let integers = [0, 1, i32::MAX];
        let (mut refused, mut ran) = (0, 0);
        for v in variables::all()
            .iter()
            .filter(|v| v.causality == Causality::Parameter)
        {
            let values: Vec<f64> = match v.ty {
                Type::Real => reals.to_vec(),
                Type::Integer => integers.iter().map(|i| f64::from(*i)).collect(),
            };
            for value in values {
                let mut i = Instance::new();
                let set = match v.ty {
                    Type::Real => i.set_real(v.vr, value),
                    Type::Integer => i.set_integer(v.vr, value as i32),
                };
                if set.is_err() {
                    refused += 1;
                    continue;
                }
                i.enter_initialization().expect("enter");
                if let Err(e) = i.exit_initialization() {
                    assert!(!e.to_string().is_empty());
                    refused += 1;
                    continue;
                }
                i.set_real(0, 0.5).expect("v");
                for k in 0..20 {
                    let _ = i.do_step(f64::from(k) * 1e-3, 1e-3);
                }
                let _ = i.get_real(10);
                ran += 1;
            }
        }
        assert!(refused > 0 && ran > 0, "refused {refused}, ran {ran}");
        let mut i = running();
        let e = i.do_step(0.0, 1e9).expect_err("a step of 1e9 s");
        assert!(e.to_string().contains("at most 1e7 s"), "{e}");
    }

    /// A NaN input is refused, and the firmware fails safe: short circuit on every phase
    /// within the firmware's latency. (The harvest controller, R_L = R_i, loads the phases
    /// before: comfort at 0.1 m/s asks for more than the short circuit gives, so it shorts.)
    #[test]
    fn a_nan_input_fails_safe_to_short_circuit() {
        let mut i = running_with(2);
        i.set_real(0, 0.1).expect("v");
        for k in 0..100 {
            i.do_step(f64::from(k) * 1e-3, 1e-3).expect("step");
        }
        assert!(
            i.get_real(17).expect("R_L a") > 0.0,
            "the firmware loads the phases"
        );
        assert!(i.set_real(0, f64::NAN).is_err());
        for k in 100..120 {
            i.do_step(f64::from(k) * 1e-3, 1e-3).expect("step");
        }
        for vr in 17..20 {
            assert_eq!(i.get_real(vr).expect("R_L"), 0.0, "phase {vr}");
        }
        assert_eq!(i.get_integer(30).expect("state"), 3, "fault");
    }
}
