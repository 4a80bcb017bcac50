//! FMI 2.0: every function of `fmi2Functions.h`, the co-simulation ones working, the
//! model-exchange ones and the optional ones answering `fmi2Error` (see [`super`]).

#![allow(unsafe_code)]

use super::{
    free_handle, get_values, into_handle, set_values, text, unsupported, with, Component, Log,
    Status, ERROR, OK,
};
use crate::instance::{FmuError, Instance};
use std::ffi::{c_char, c_int, c_uint, c_void, CString};
use std::panic::catch_unwind;

const CO_SIMULATION: c_int = 1;

/// `fmi2CallbackLogger`.
pub type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    logger: Option<Logger>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    component_environment: *mut c_void,
}

/// `fmi2GetTypesPlatform`.
#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// `fmi2GetVersion`.
#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// `fmi2Instantiate`: a co-simulation instance, or null (with the reason logged) for another
/// FMU type, another GUID or no callbacks.
///
/// # Safety
/// The pointers are the importer's, as FMI 2.0 §2.1.5 says: NUL-terminated strings (or null)
/// and a callback structure that outlives the instance.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    _resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    _logging_on: c_int,
) -> *mut c_void {
    let result = catch_unwind(|| {
        // SAFETY: null or the importer's callback structure.
        let callbacks = unsafe { functions.as_ref() };
        // SAFETY: null or NUL-terminated strings of the importer's.
        let (name, guid) = unsafe { (text(instance_name), text(guid)) };
        let comp = Box::new(Component {
            instance: Instance::new(),
            log: Log::Fmi2 {
                logger: callbacks.and_then(|f| f.logger),
                environment: callbacks.map_or(std::ptr::null_mut(), |f| f.component_environment),
                name: CString::new(name.unwrap_or_default()).unwrap_or_default(),
            },
        });
        let refused = if fmu_type != CO_SIMULATION {
            Some("this FMU is for co-simulation only".to_string())
        } else {
            match guid {
                Some(g) if g == crate::GUID => None,
                other => Some(format!(
                    "GUID {other:?} is not this FMU's ({})",
                    crate::GUID
                )),
            }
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

/// `fmi2FreeInstance`.
///
/// # Safety
/// `c` is null or an instance of this library not freed yet.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    // SAFETY: as this function's contract says.
    unsafe { free_handle(c) }
}

/// `fmi2SetDebugLogging`: the FMU logs only errors, always; the categories are accepted.
#[no_mangle]
pub extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    _logging_on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |_| OK)
}

/// `fmi2SetupExperiment`.
#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> Status {
    super::call(c, |i| i.setup_experiment(start_time))
}

/// `fmi2EnterInitializationMode`.
#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    super::call(c, Instance::enter_initialization)
}

/// `fmi2ExitInitializationMode`.
#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    super::exit_initialization(c)
}

/// `fmi2Terminate`.
#[no_mangle]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    super::terminate(c)
}

/// `fmi2Reset`.
#[no_mangle]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    super::reset(c)
}

/// `fmi2GetReal`.
#[no_mangle]
pub extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut f64) -> Status {
    get_values(c, vr, n, v, n, Instance::get_real)
}

/// `fmi2GetInteger`.
#[no_mangle]
pub extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *mut c_int,
) -> Status {
    get_values(c, vr, n, v, n, Instance::get_integer)
}

/// `fmi2GetBoolean`: the FMU has no Boolean variable.
#[no_mangle]
pub extern "C" fn fmi2GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *mut c_int,
) -> Status {
    get_values(c, vr, n, v, n, |_, vr| {
        Err(FmuError::NoSuchType { vr, ty: "Boolean" })
    })
}

/// `fmi2GetString`: the FMU has no String variable.
#[no_mangle]
pub extern "C" fn fmi2GetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *mut *const c_char,
) -> Status {
    get_values(c, vr, n, v, n, |_, vr| {
        Err(FmuError::NoSuchType { vr, ty: "String" })
    })
}

/// `fmi2SetReal`.
#[no_mangle]
pub extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const f64,
) -> Status {
    set_values(c, vr, n, v, n, Instance::set_real)
}

/// `fmi2SetInteger`.
#[no_mangle]
pub extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const c_int,
) -> Status {
    set_values(c, vr, n, v, n, Instance::set_integer)
}

/// `fmi2SetBoolean`: the FMU has no Boolean variable.
#[no_mangle]
pub extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const c_int,
) -> Status {
    set_values(c, vr, n, v, n, |_, vr, _| {
        Err(FmuError::NoSuchType { vr, ty: "Boolean" })
    })
}

/// `fmi2SetString`: the FMU has no String variable.
#[no_mangle]
pub extern "C" fn fmi2SetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const *const c_char,
) -> Status {
    set_values(c, vr, n, v, n, |_, vr, _| {
        Err(FmuError::NoSuchType { vr, ty: "String" })
    })
}

/// `fmi2GetFMUstate`: not supported (canGetAndSetFMUstate="false").
#[no_mangle]
pub extern "C" fn fmi2GetFMUstate(c: *mut c_void, _state: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2GetFMUstate")
}

/// `fmi2SetFMUstate`: not supported.
#[no_mangle]
pub extern "C" fn fmi2SetFMUstate(c: *mut c_void, _state: *mut c_void) -> Status {
    unsupported(c, "fmi2SetFMUstate")
}

/// `fmi2FreeFMUstate`: not supported.
#[no_mangle]
pub extern "C" fn fmi2FreeFMUstate(c: *mut c_void, _state: *mut *mut c_void) -> Status {
    unsupported(c, "fmi2FreeFMUstate")
}

/// `fmi2SerializedFMUstateSize`: not supported (canSerializeFMUstate="false").
#[no_mangle]
pub extern "C" fn fmi2SerializedFMUstateSize(
    c: *mut c_void,
    _state: *mut c_void,
    _size: *mut usize,
) -> Status {
    unsupported(c, "fmi2SerializedFMUstateSize")
}

/// `fmi2SerializeFMUstate`: not supported.
#[no_mangle]
pub extern "C" fn fmi2SerializeFMUstate(
    c: *mut c_void,
    _state: *mut c_void,
    _bytes: *mut c_char,
    _size: usize,
) -> Status {
    unsupported(c, "fmi2SerializeFMUstate")
}

/// `fmi2DeSerializeFMUstate`: not supported.
#[no_mangle]
pub extern "C" fn fmi2DeSerializeFMUstate(
    c: *mut c_void,
    _bytes: *const c_char,
    _size: usize,
    _state: *mut *mut c_void,
) -> Status {
    unsupported(c, "fmi2DeSerializeFMUstate")
}

/// `fmi2GetDirectionalDerivative`: not supported (providesDirectionalDerivative="false").
#[no_mangle]
pub extern "C" fn fmi2GetDirectionalDerivative(
    c: *mut c_void,
    _unknown: *const c_uint,
    _n_unknown: usize,
    _known: *const c_uint,
    _n_known: usize,
    _dv_known: *const f64,
    _dv_unknown: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetDirectionalDerivative")
}

/// `fmi2SetRealInputDerivatives`: not supported (canInterpolateInputs="false": inputs are
/// held over a step).
#[no_mangle]
pub extern "C" fn fmi2SetRealInputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _value: *const f64,
) -> Status {
    unsupported(c, "fmi2SetRealInputDerivatives")
}

/// `fmi2GetRealOutputDerivatives`: not supported (maxOutputDerivativeOrder="0").
#[no_mangle]
pub extern "C" fn fmi2GetRealOutputDerivatives(
    c: *mut c_void,
    _vr: *const c_uint,
    _n: usize,
    _order: *const c_int,
    _value: *mut f64,
) -> Status {
    unsupported(c, "fmi2GetRealOutputDerivatives")
}

/// `fmi2DoStep`: the 1 ms ticks of `[t, t + h]` with the inputs held; synchronous.
#[no_mangle]
pub extern "C" fn fmi2DoStep(
    c: *mut c_void,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: c_int,
) -> Status {
    super::call(c, |i| {
        i.do_step(current_communication_point, communication_step_size)
    })
}

/// `fmi2CancelStep`: steps are synchronous, so there is never one to cancel.
#[no_mangle]
pub extern "C" fn fmi2CancelStep(c: *mut c_void) -> Status {
    unsupported(c, "fmi2CancelStep (steps are synchronous)")
}

/// `fmi2GetStatus`: no asynchronous step, so no status to ask for.
#[no_mangle]
pub extern "C" fn fmi2GetStatus(c: *mut c_void, _kind: c_int, _value: *mut Status) -> Status {
    unsupported(c, "fmi2GetStatus")
}

/// `fmi2GetRealStatus`: `fmi2LastSuccessfulTime` is not needed (steps never end early).
#[no_mangle]
pub extern "C" fn fmi2GetRealStatus(c: *mut c_void, _kind: c_int, _value: *mut f64) -> Status {
    unsupported(c, "fmi2GetRealStatus")
}

/// `fmi2GetIntegerStatus`.
#[no_mangle]
pub extern "C" fn fmi2GetIntegerStatus(c: *mut c_void, _kind: c_int, _value: *mut c_int) -> Status {
    unsupported(c, "fmi2GetIntegerStatus")
}

/// `fmi2GetBooleanStatus`: `fmi2Terminated` is never asked for (the FMU never ends a run).
#[no_mangle]
pub extern "C" fn fmi2GetBooleanStatus(c: *mut c_void, _kind: c_int, _value: *mut c_int) -> Status {
    unsupported(c, "fmi2GetBooleanStatus")
}

/// `fmi2GetStringStatus`.
#[no_mangle]
pub extern "C" fn fmi2GetStringStatus(
    c: *mut c_void,
    _kind: c_int,
    _value: *mut *const c_char,
) -> Status {
    unsupported(c, "fmi2GetStringStatus")
}

/// Model exchange is not provided (the FMU is co-simulation only): these answer `fmi2Error`.
macro_rules! not_model_exchange {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[doc = concat!("`", stringify!($name), "`: model exchange, not provided (`fmi2Error`).")]
        #[no_mangle]
        pub extern "C" fn $name(c: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            unsupported(c, stringify!($name))
        }
    )*};
}

not_model_exchange! {
    fmi2EnterEventMode();
    fmi2NewDiscreteStates(info: *mut c_void);
    fmi2EnterContinuousTimeMode();
    fmi2CompletedIntegratorStep(no_prior: c_int, enter_event_mode: *mut c_int, terminate: *mut c_int);
    fmi2SetTime(time: f64);
    fmi2SetContinuousStates(x: *const f64, nx: usize);
    fmi2GetDerivatives(derivatives: *mut f64, nx: usize);
    fmi2GetEventIndicators(indicators: *mut f64, ni: usize);
    fmi2GetContinuousStates(x: *mut f64, nx: usize);
    fmi2GetNominalsOfContinuousStates(nominals: *mut f64, nx: usize);
}
