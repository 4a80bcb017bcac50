//! The FMI C ABIs: [`fmi2`] (FMI 2.0) and [`fmi3`] (FMI 3.0), co-simulation, in one shared
//! library (their symbols do not clash; each `.fmu` declares one version). This module and its
//! two files are the only `unsafe` code of the workspace: they read the importer's pointers and
//! hand safe values to [`crate::instance::Instance`].
//!
//! Rules kept by every function here:
//! - A null instance, or a null array with a non-zero length, is an error status; nothing is
//!   read through it.
//! - No panic crosses into the importer: each body runs under `catch_unwind`, and a panic is
//!   the fatal status with a message to the logger.
//! - A refused call is the error status with the reason through the importer's logger
//!   (category `logStatusError`); the importer's process is never aborted.
//! - What the standard makes optional and this FMU does not do (model exchange, scheduled
//!   execution, FMU state, derivatives, clocks, asynchronous steps) answers the error status
//!   ("not supported"), as the model description's capability flags say.

#![allow(unsafe_code)]

pub mod fmi2;
pub mod fmi3;

use crate::instance::{FmuError, Instance};
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// `fmi2Status` / `fmi3Status` (the same values).
pub type Status = c_int;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;

/// Where an instance's messages go: its importer's logger, as its FMI version calls it.
enum Log {
    Fmi2 {
        logger: Option<fmi2::Logger>,
        environment: *mut c_void,
        name: CString,
    },
    Fmi3 {
        logger: Option<fmi3::Logger>,
        environment: *mut c_void,
    },
}

/// What an `fmi2Component` / `fmi3Instance` points to.
struct Component {
    instance: Instance,
    log: Log,
}

impl Component {
    fn log(&self, status: Status, category: &CStr, message: &str) {
        // A message with a NUL in it is cut there.
        let text = CString::new(message.split('\0').next().unwrap_or_default()).unwrap_or_default();
        match &self.log {
            Log::Fmi2 {
                logger: Some(logger),
                environment,
                name,
            } => {
                // SAFETY: the importer gave this logger for the instance's lifetime; every
                // string passed is NUL-terminated and lives across the call; the message goes
                // through "%s", so no `%` in it is read as a format.
                unsafe {
                    logger(
                        *environment,
                        name.as_ptr(),
                        status,
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        text.as_ptr(),
                    );
                }
            }
            Log::Fmi3 {
                logger: Some(logger),
                environment,
            } => {
                // SAFETY: as above; FMI 3.0's logger takes the message as it is.
                unsafe { logger(*environment, status, category.as_ptr(), text.as_ptr()) }
            }
            _ => {}
        }
    }

    /// The status of a result: OK, or the error logged and the error status.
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

/// Runs `body` on the instance behind `c`: the error status for a null pointer, the fatal one
/// for a panic.
fn with(c: *mut c_void, body: impl FnOnce(&mut Component) -> Status) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: a non-null instance pointer is one this library returned from an instantiate
    // function and the importer has not freed (FMI 2.0 §2.1.5, FMI 3.0 §2.3.1); one thread
    // calls an instance at a time.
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

/// The new instance as the pointer an importer holds.
fn into_handle(comp: Box<Component>) -> *mut c_void {
    Box::into_raw(comp).cast::<c_void>()
}

/// Frees an instance made by [`into_handle`].
///
/// SAFETY: `c` is null or a handle of [`into_handle`] not freed yet.
unsafe fn free_handle(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: made by Box::into_raw, freed once (the importer's rule).
        drop(unsafe { Box::from_raw(c.cast::<Component>()) });
    }
}

/// A NUL-terminated string of the importer's, or None for null.
///
/// SAFETY: `p` is null or a NUL-terminated string that lives across the call.
unsafe fn text(p: *const c_char) -> Option<String> {
    // SAFETY: as the caller guarantees.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// The array behind `ptr` of `n` values, or None when it is null with `n > 0`.
///
/// SAFETY: the caller passes the importer's array with its length.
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
        "a null array with a non-zero length, or fewer values than references",
    );
    ERROR
}

/// Gets `n` values by reference with `get` into `values` (of `n_values`: at least `n`, one
/// value per scalar variable).
fn get_values<T: Copy>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    values: *mut T,
    n_values: usize,
    get: impl Fn(&Instance, u32) -> Result<T, FmuError>,
) -> Status {
    with(c, |comp| {
        // SAFETY: the importer's arrays of `n` and `n_values` elements.
        let (Some(vr), Some(values)) = (unsafe { slice(vr, n) }, unsafe {
            slice_mut(values, n_values)
        }) else {
            return null_array(comp);
        };
        if values.len() < vr.len() {
            return null_array(comp);
        }
        for (r, out) in vr.iter().zip(values.iter_mut()) {
            match get(&comp.instance, *r) {
                Ok(v) => *out = v,
                Err(e) => return comp.status(Err(e)),
            }
        }
        OK
    })
}

/// Sets `n` values by reference with `set`; the first refused value makes it an error.
fn set_values<T: Copy>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    values: *const T,
    n_values: usize,
    set: impl Fn(&mut Instance, u32, T) -> Result<(), FmuError>,
) -> Status {
    with(c, |comp| {
        // SAFETY: the importer's arrays of `n` and `n_values` elements.
        let (Some(vr), Some(values)) =
            (unsafe { slice(vr, n) }, unsafe { slice(values, n_values) })
        else {
            return null_array(comp);
        };
        if values.len() < vr.len() {
            return null_array(comp);
        }
        for (r, v) in vr.iter().zip(values) {
            if let Err(e) = set(&mut comp.instance, *r, *v) {
                return comp.status(Err(e));
            }
        }
        OK
    })
}

/// One call on the instance behind `c` whose result is its status (OK, or the error logged).
fn call(c: *mut c_void, f: impl FnOnce(&mut Instance) -> Result<(), FmuError>) -> Status {
    with(c, |comp| {
        let r = f(&mut comp.instance);
        comp.status(r)
    })
}

/// Leaving initialization, both versions: the parameters are read and the loop built; an
/// instance whose parameters are refused is failed (only reset or free may follow).
fn exit_initialization(c: *mut c_void) -> Status {
    call(c, |i| {
        let r = i.exit_initialization();
        if r.is_err() {
            i.fail();
        }
        r
    })
}

/// `fmi2Terminate` / `fmi3Terminate`.
fn terminate(c: *mut c_void) -> Status {
    call(c, Instance::terminate)
}

/// `fmi2Reset` / `fmi3Reset`: back to the start values.
fn reset(c: *mut c_void) -> Status {
    call(c, |i| {
        i.reset();
        Ok(())
    })
}

/// A function this FMU does not support: the error status, logged.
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
