//! The FMI 2.0 C ABI (co-simulation): every function of `fmi2Functions.h` an FMU exports for
//! co-simulation, and the common ones. This module is the only `unsafe` code of the workspace:
//! it reads the importer's pointers and hands safe values to [`crate::instance::Instance`].
//!
//! Rules kept by every function here:
//! - A null instance, or a null array with a non-zero length, is `fmi2Error`; nothing is read
//!   through it.
//! - No panic crosses into the importer: each body runs under `catch_unwind`, and a panic is
//!   `fmi2Fatal` with a message to the logger.
//! - A refused call is `fmi2Error` with the reason through the logger callback (category
//!   `logStatusError`); the importer's process is never aborted.
//! - What FMI 2.0 makes optional and this FMU does not do (FMU state, directional derivatives,
//!   input derivatives, asynchronous steps) answers `fmi2Error` ("not supported"), as the
//!   model description's capability flags say.

#![allow(unsafe_code)]

use crate::instance::{FmuError, Instance};
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

type Status = c_int;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;

const CO_SIMULATION: c_int = 1;

/// `fmi2CallbackLogger`.
type Logger =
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

/// What `fmi2Component` points to.
struct Component {
    instance: Instance,
    name: CString,
    logger: Option<Logger>,
    environment: *mut c_void,
}

impl Component {
    fn log(&self, status: Status, category: &CStr, message: &str) {
        let Some(logger) = self.logger else {
            return;
        };
        // A message with a NUL in it is cut there.
        let text = CString::new(message.split('\0').next().unwrap_or_default()).unwrap_or_default();
        // SAFETY: the importer gave this logger for this instance's lifetime; every string
        // passed is NUL-terminated and lives across the call; the message goes through "%s", so
        // no `%` in it is read as a format.
        unsafe {
            logger(
                self.environment,
                self.name.as_ptr(),
                status,
                category.as_ptr(),
                c"%s".as_ptr(),
                text.as_ptr(),
            );
        }
    }

    /// The status of a result: OK, or the error logged, the instance failed, and `fmi2Error`.
    fn status(&mut self, result: Result<(), FmuError>) -> Status {
        match result {
            Ok(()) => OK,
            Err(e) => {
                self.log(ERROR, c"logStatusError", &e.to_string());
                ERROR
            }
        }
    }
}

/// Runs `body` on the instance behind `c`: `fmi2Error` for a null pointer, `fmi2Fatal` for a
/// panic.
fn with(c: *mut c_void, body: impl FnOnce(&mut Component) -> Status) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null fmi2Component is one this library returned from fmi2Instantiate and
    // the importer has not freed (FMI 2.0 §2.1.5); one thread calls an instance at a time.
    let comp = unsafe { &mut *c.cast::<Component>() };
    match catch_unwind(AssertUnwindSafe(|| body(comp))) {
        Ok(status) => status,
        Err(_) => {
            comp.log(
                FATAL,
                c"logStatusFatal",
                "internal error (a panic in the FMU)",
            );
            comp.instance.fail();
            FATAL
        }
    }
}

/// The array behind `ptr` of `n` values, or None when it is null with `n > 0`.
///
/// SAFETY: the caller passes the importer's array with its length (FMI 2.0 §2.1.7).
unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: non-null, `n` elements, as the caller guarantees.
        Some(unsafe { std::slice::from_raw_parts(ptr, n) })
    }
}

/// As [`slice`], mutable.
///
/// SAFETY: as [`slice`].
unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if ptr.is_null() {
        None
    } else {
        // SAFETY: non-null, `n` elements, as the caller guarantees.
        Some(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
    }
}

fn null_array(comp: &Component) -> Status {
    comp.log(
        ERROR,
        c"logStatusError",
        "a null array with a non-zero length",
    );
    ERROR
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
        let text = |p: *const c_char| {
            // SAFETY: null or a NUL-terminated string of the importer's.
            (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        };
        let name = text(instance_name).unwrap_or_default();
        let comp = Box::new(Component {
            instance: Instance::new(),
            name: CString::new(name).unwrap_or_default(),
            logger: callbacks.and_then(|f| f.logger),
            environment: callbacks.map_or(std::ptr::null_mut(), |f| f.component_environment),
        });
        let refused = if fmu_type != CO_SIMULATION {
            Some("this FMU is for co-simulation only".to_string())
        } else {
            match text(guid) {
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
            None => Box::into_raw(comp).cast::<c_void>(),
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
    if !c.is_null() {
        // SAFETY: made by Box::into_raw in fmi2Instantiate, freed once (the importer's rule).
        drop(unsafe { Box::from_raw(c.cast::<Component>()) });
    }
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
    with(c, |comp| {
        let r = comp.instance.setup_experiment(start_time);
        comp.status(r)
    })
}

/// `fmi2EnterInitializationMode`.
#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    with(c, |comp| {
        let r = comp.instance.enter_initialization();
        comp.status(r)
    })
}

/// `fmi2ExitInitializationMode`.
#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |comp| {
        let r = comp.instance.exit_initialization();
        if r.is_err() {
            comp.instance.fail();
        }
        comp.status(r)
    })
}

/// `fmi2Terminate`.
#[no_mangle]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    with(c, |comp| {
        let r = comp.instance.terminate();
        comp.status(r)
    })
}

/// `fmi2Reset`.
#[no_mangle]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    with(c, |comp| {
        comp.instance.reset();
        OK
    })
}

/// Gets `n` values by reference with `get`.
fn get_values<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *mut T,
    get: impl Fn(&Instance, u32) -> Result<T, FmuError>,
) -> Status {
    with(c, |comp| {
        // SAFETY: the importer's arrays of `n` elements (FMI 2.0 §2.1.7).
        let (Some(vr), Some(values)) = (unsafe { slice(vr, n) }, unsafe { slice_mut(values, n) })
        else {
            return null_array(comp);
        };
        for (r, out) in vr.iter().zip(values.iter_mut()) {
            match get(&comp.instance, *r) {
                Ok(v) => *out = v,
                Err(e) => return comp.status(Err(e)),
            }
        }
        OK
    })
}

/// Sets `n` values by reference with `set`; the first refused value makes it `fmi2Error`.
fn set_values<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *const T,
    set: impl Fn(&mut Instance, u32, T) -> Result<(), FmuError>,
) -> Status {
    with(c, |comp| {
        // SAFETY: the importer's arrays of `n` elements (FMI 2.0 §2.1.7).
        let (Some(vr), Some(values)) = (unsafe { slice(vr, n) }, unsafe { slice(values, n) })
        else {
            return null_array(comp);
        };
        for (r, v) in vr.iter().zip(values) {
            if let Err(e) = set(&mut comp.instance, *r, *v) {
                return comp.status(Err(e));
            }
        }
        OK
    })
}

/// `fmi2GetReal`.
#[no_mangle]
pub extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const c_uint, n: usize, v: *mut f64) -> Status {
    get_values(c, vr, n, v, Instance::get_real)
}

/// `fmi2GetInteger`.
#[no_mangle]
pub extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *mut c_int,
) -> Status {
    get_values(c, vr, n, v, Instance::get_integer)
}

/// `fmi2GetBoolean`: the FMU has no Boolean variable.
#[no_mangle]
pub extern "C" fn fmi2GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *mut c_int,
) -> Status {
    get_values(c, vr, n, v, |_, vr| Err(no_variable(vr, "Boolean")))
}

/// `fmi2GetString`: the FMU has no String variable.
#[no_mangle]
pub extern "C" fn fmi2GetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *mut *const c_char,
) -> Status {
    get_values(c, vr, n, v, |_, vr| Err(no_variable(vr, "String")))
}

fn no_variable(vr: u32, ty: &str) -> FmuError {
    FmuError::Loop(format!(
        "value reference {vr}: this FMU has no {ty} variable"
    ))
}

/// `fmi2SetReal`.
#[no_mangle]
pub extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const f64,
) -> Status {
    set_values(c, vr, n, v, Instance::set_real)
}

/// `fmi2SetInteger`.
#[no_mangle]
pub extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const c_int,
) -> Status {
    set_values(c, vr, n, v, Instance::set_integer)
}

/// `fmi2SetBoolean`: the FMU has no Boolean variable.
#[no_mangle]
pub extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const c_int,
) -> Status {
    set_values(c, vr, n, v, |_, vr, _| Err(no_variable(vr, "Boolean")))
}

/// `fmi2SetString`: the FMU has no String variable.
#[no_mangle]
pub extern "C" fn fmi2SetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    v: *const *const c_char,
) -> Status {
    set_values(c, vr, n, v, |_, vr, _| Err(no_variable(vr, "String")))
}

/// An optional function this FMU does not support: `fmi2Error`, logged.
fn unsupported(c: *mut c_void, name: &str) -> Status {
    with(c, |comp| {
        comp.log(
            ERROR,
            c"logStatusError",
            &format!("{name} is not supported by this FMU (see its capability flags)"),
        );
        ERROR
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
    with(c, |comp| {
        let r = comp
            .instance
            .do_step(current_communication_point, communication_step_size);
        comp.status(r)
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
