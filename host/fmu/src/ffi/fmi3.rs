//! FMI 3.0: every function of `fmi3Functions.h`, the co-simulation ones working, the rest
//! (model exchange, scheduled execution, event mode, clocks, FMU state, derivatives) answering
//! `fmi3Error` (see [`super`]). Float64 variables are the instance's reals, Int32 its
//! integers; the FMU has no variable of the other types.

#![allow(unsafe_code)]

use super::{
    free_handle, get_values, into_handle, set_values, text, unsupported, with, Component, Log,
    Status, ERROR, OK,
};
use crate::instance::{FmuError, Instance};
use std::ffi::{c_char, c_void};
use std::panic::catch_unwind;

/// `fmi3LogMessageCallback`.
pub type Logger = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

/// `fmi3GetVersion`.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// `fmi3SetDebugLogging`: the FMU logs only errors, always; the categories are accepted.
#[no_mangle]
pub extern "C" fn fmi3SetDebugLogging(
    c: *mut c_void,
    _logging_on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |_| OK)
}

/// `fmi3InstantiateCoSimulation`: an instance, or null (with the reason logged) for another
/// instantiation token or an importer that wants event mode (this FMU has none).
///
/// # Safety
/// The pointers are the importer's, as FMI 3.0 §4.3.1 says: NUL-terminated strings (or null)
/// and callbacks that outlive the instance.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate_variables: *const u32,
    _n_required_intermediate_variables: usize,
    instance_environment: *mut c_void,
    log_message: Option<Logger>,
    _intermediate_update: *mut c_void,
) -> *mut c_void {
    let result = catch_unwind(|| {
        let _ = instance_name;
        // SAFETY: null or a NUL-terminated string of the importer's.
        let token = unsafe { text(instantiation_token) };
        let comp = Box::new(Component {
            instance: Instance::new(),
            log: Log::Fmi3 {
                logger: log_message,
                environment: instance_environment,
            },
        });
        let refused = match token {
            Some(t) if t != crate::GUID => Some(format!(
                "instantiation token {t:?} is not this FMU's ({})",
                crate::GUID
            )),
            None => Some("no instantiation token".to_string()),
            Some(_) if event_mode_used => {
                Some("this FMU has no event mode (hasEventMode=\"false\")".to_string())
            }
            Some(_) => None,
        };
        match refused {
            Some(why) => {
                comp.log(ERROR, c"logStatusError", &why);
                std::ptr::null_mut()
            }
            None => into_handle(comp),
        }
    });
    result.unwrap_or(std::ptr::null_mut())
}

/// `fmi3FreeInstance`.
///
/// # Safety
/// `c` is null or an instance of this library not freed yet.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
    // SAFETY: as this function's contract says.
    unsafe { free_handle(c) }
}

/// `fmi3EnterInitializationMode`: the start time (tolerance and stop time are not needed: the
/// loop is fixed-step and runs until the importer stops).
#[no_mangle]
pub extern "C" fn fmi3EnterInitializationMode(
    c: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    super::call(c, |i| {
        i.setup_experiment(start_time)
            .and_then(|()| i.enter_initialization())
    })
}

/// `fmi3ExitInitializationMode`: into step mode (no event mode).
#[no_mangle]
pub extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> Status {
    super::exit_initialization(c)
}

/// `fmi3Terminate`.
#[no_mangle]
pub extern "C" fn fmi3Terminate(c: *mut c_void) -> Status {
    super::terminate(c)
}

/// `fmi3Reset`.
#[no_mangle]
pub extern "C" fn fmi3Reset(c: *mut c_void) -> Status {
    super::reset(c)
}

/// `fmi3GetFloat64`.
#[no_mangle]
pub extern "C" fn fmi3GetFloat64(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    get_values(c, vr, n, values, n_values, Instance::get_real)
}

/// `fmi3GetInt32`.
#[no_mangle]
pub extern "C" fn fmi3GetInt32(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    values: *mut i32,
    n_values: usize,
) -> Status {
    get_values(c, vr, n, values, n_values, Instance::get_integer)
}

/// `fmi3SetFloat64`. A non-finite input is refused and makes the firmware fail safe.
#[no_mangle]
pub extern "C" fn fmi3SetFloat64(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    set_values(c, vr, n, values, n_values, Instance::set_real)
}

/// `fmi3SetInt32`.
#[no_mangle]
pub extern "C" fn fmi3SetInt32(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    values: *const i32,
    n_values: usize,
) -> Status {
    set_values(c, vr, n, values, n_values, Instance::set_integer)
}

/// The getters and setters of types the FMU has no variable of: OK for no value reference,
/// else `fmi3Error` naming the reference.
macro_rules! no_variables_of {
    ($($get:ident, $set:ident: $ty:ty, $name:literal;)*) => {$(
        #[doc = concat!("`", stringify!($get), "`: the FMU has no ", $name, " variable.")]
        #[no_mangle]
        pub extern "C" fn $get(
            c: *mut c_void,
            vr: *const u32,
            n: usize,
            values: *mut $ty,
            n_values: usize,
        ) -> Status {
            get_values(c, vr, n, values, n_values, |_, vr| {
                Err(FmuError::NoSuchType { vr, ty: $name })
            })
        }

        #[doc = concat!("`", stringify!($set), "`: the FMU has no ", $name, " variable.")]
        #[no_mangle]
        pub extern "C" fn $set(
            c: *mut c_void,
            vr: *const u32,
            n: usize,
            values: *const $ty,
            n_values: usize,
        ) -> Status {
            set_values(c, vr, n, values, n_values, |_, vr, _| {
                Err(FmuError::NoSuchType { vr, ty: $name })
            })
        }
    )*};
}

no_variables_of! {
    fmi3GetFloat32, fmi3SetFloat32: f32, "Float32";
    fmi3GetInt8, fmi3SetInt8: i8, "Int8";
    fmi3GetUInt8, fmi3SetUInt8: u8, "UInt8";
    fmi3GetInt16, fmi3SetInt16: i16, "Int16";
    fmi3GetUInt16, fmi3SetUInt16: u16, "UInt16";
    fmi3GetUInt32, fmi3SetUInt32: u32, "UInt32";
    fmi3GetInt64, fmi3SetInt64: i64, "Int64";
    fmi3GetUInt64, fmi3SetUInt64: u64, "UInt64";
    fmi3GetBoolean, fmi3SetBoolean: bool, "Boolean";
    fmi3GetString, fmi3SetString: *const c_char, "String";
}

/// `fmi3DoStep`: the 1 ms ticks of `[t, t + h]` with the inputs held; never an event, an early
/// return or the end of the simulation.
///
/// # Safety
/// The four out-pointers are null or the importer's.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    c: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    let status = super::call(c, |i| {
        i.do_step(current_communication_point, communication_step_size)
    });
    let reached = if status == OK {
        current_communication_point + communication_step_size
    } else {
        current_communication_point
    };
    // SAFETY: each is null or points to the importer's value, written once.
    unsafe {
        for flag in [event_handling_needed, terminate_simulation, early_return] {
            if let Some(f) = flag.as_mut() {
                *f = false;
            }
        }
        if let Some(t) = last_successful_time.as_mut() {
            *t = reached;
        }
    }
    status
}

/// Functions of what this FMU does not provide: `fmi3Error`, logged.
macro_rules! not_provided {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: not provided by this FMU (`fmi3Error`).")]
        #[no_mangle]
        #[allow(clippy::too_many_arguments)]
        pub extern "C" fn $name(c: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            unsupported(c, stringify!($name))
        }
    )*};
}

not_provided! {
    fmi3EnterEventMode();
    fmi3EnterStepMode();
    fmi3GetBinary(vr: *const u32, n: usize, sizes: *mut usize, values: *mut *const u8, n_values: usize);
    fmi3SetBinary(vr: *const u32, n: usize, sizes: *const usize, values: *const *const u8, n_values: usize);
    fmi3GetClock(vr: *const u32, n: usize, values: *mut bool);
    fmi3SetClock(vr: *const u32, n: usize, values: *const bool);
    fmi3GetNumberOfVariableDependencies(vr: u32, n: *mut usize);
    fmi3GetVariableDependencies(dependent: u32, element_of_dependent: *mut usize, independents: *mut u32, element_of_independents: *mut usize, kinds: *mut i32, n: usize);
    fmi3GetFMUState(state: *mut *mut c_void);
    fmi3SetFMUState(state: *mut c_void);
    fmi3FreeFMUState(state: *mut *mut c_void);
    fmi3SerializedFMUStateSize(state: *mut c_void, size: *mut usize);
    fmi3SerializeFMUState(state: *mut c_void, bytes: *mut u8, size: usize);
    fmi3DeserializeFMUState(bytes: *const u8, size: usize, state: *mut *mut c_void);
    fmi3GetDirectionalDerivative(unknowns: *const u32, n_unknowns: usize, knowns: *const u32, n_knowns: usize, seed: *const f64, n_seed: usize, sensitivity: *mut f64, n_sensitivity: usize);
    fmi3GetAdjointDerivative(unknowns: *const u32, n_unknowns: usize, knowns: *const u32, n_knowns: usize, seed: *const f64, n_seed: usize, sensitivity: *mut f64, n_sensitivity: usize);
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
    fmi3GetIntervalDecimal(vr: *const u32, n: usize, intervals: *mut f64, qualifiers: *mut i32);
    fmi3GetIntervalFraction(vr: *const u32, n: usize, counters: *mut u64, resolutions: *mut u64, qualifiers: *mut i32);
    fmi3GetShiftDecimal(vr: *const u32, n: usize, shifts: *mut f64);
    fmi3GetShiftFraction(vr: *const u32, n: usize, counters: *mut u64, resolutions: *mut u64);
    fmi3SetIntervalDecimal(vr: *const u32, n: usize, intervals: *const f64);
    fmi3SetIntervalFraction(vr: *const u32, n: usize, counters: *const u64, resolutions: *const u64);
    fmi3SetShiftDecimal(vr: *const u32, n: usize, shifts: *const f64);
    fmi3SetShiftFraction(vr: *const u32, n: usize, counters: *const u64, resolutions: *const u64);
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(need_update: *mut bool, terminate: *mut bool, nominals_changed: *mut bool, values_changed: *mut bool, next_event_defined: *mut bool, next_event_time: *mut f64);
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(no_prior: bool, enter_event_mode: *mut bool, terminate: *mut bool);
    fmi3SetTime(time: f64);
    fmi3SetContinuousStates(x: *const f64, nx: usize);
    fmi3GetContinuousStateDerivatives(derivatives: *mut f64, nx: usize);
    fmi3GetEventIndicators(indicators: *mut f64, ni: usize);
    fmi3GetContinuousStates(x: *mut f64, nx: usize);
    fmi3GetNominalsOfContinuousStates(nominals: *mut f64, nx: usize);
    fmi3GetNumberOfEventIndicators(n: *mut usize);
    fmi3GetNumberOfContinuousStates(n: *mut usize);
    fmi3GetOutputDerivatives(vr: *const u32, n: usize, orders: *const i32, values: *mut f64, n_values: usize);
    fmi3ActivateModelPartition(clock: u32, activation_time: f64);
}

/// `fmi3InstantiateModelExchange`: model exchange is not provided; null, with the reason
/// logged.
#[no_mangle]
pub extern "C" fn fmi3InstantiateModelExchange(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: Option<Logger>,
) -> *mut c_void {
    refuse_instance(instance_environment, log_message, "model exchange")
}

/// `fmi3InstantiateScheduledExecution`: scheduled execution is not provided; null, with the
/// reason logged.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    _instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    instance_environment: *mut c_void,
    log_message: Option<Logger>,
    _clock_update: *mut c_void,
    _lock_preemption: *mut c_void,
    _unlock_preemption: *mut c_void,
) -> *mut c_void {
    refuse_instance(instance_environment, log_message, "scheduled execution")
}

fn refuse_instance(environment: *mut c_void, logger: Option<Logger>, what: &str) -> *mut c_void {
    let comp = Component {
        instance: Instance::new(),
        log: Log::Fmi3 {
            logger,
            environment,
        },
    };
    let _ = catch_unwind(std::panic::AssertUnwindSafe(|| {
        comp.log(
            ERROR,
            c"logStatusError",
            &format!("this FMU provides co-simulation only, not {what}"),
        );
    }));
    std::ptr::null_mut()
}
