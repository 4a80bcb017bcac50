//! `recd fmu` as a Python vehicle-model user meets it: FMPy (PyPI, in `target/tmp/py-fmpy`
//! from `cargo xtask setup`) validates the FMU, FMI 3.0 and 2.0, and drives it through its C
//! functions. The force trace of a sine stroke is the same, bit for bit, as the engine's closed
//! loop on the damper alone with the same inputs; two instances in one process do not share
//! state; a fault set through the parameters ends in short circuit with the latency `recd sim`
//! reports for it; every function of the standard's headers (as FMPy ships them) is exported.

mod common;

use common::{recd, s, stderr, temp_dir};
use recd_engine::closed_loop::{
    ClosedLoop, ClosedLoopConfig, Controller, DamperAlone, StrokeInput,
};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn python() -> &'static Path {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(|| common::python("py-fmpy"))
}

/// The FMU of FMI `version` (2 or 3), built once by `recd fmu` into the tests' folder.
fn fmu(version: u8) -> &'static Path {
    static FMU: [OnceLock<PathBuf>; 2] = [OnceLock::new(), OnceLock::new()];
    FMU[usize::from(version == 3)].get_or_init(|| {
        let out = temp_dir("fmu", &format!("build-{version}")).join("rec-damper.fmu");
        let o = recd(&["fmu", "--fmi", &version.to_string(), "--out", s(&out)]);
        assert!(o.status.success(), "recd fmu: {}", stderr(&o));
        out
    })
}

const VERSIONS: [u8; 2] = [3, 2];

/// What every script starts with: `open_fmu(path, name)` instantiates and initializes an
/// instance of either version behind one set of calls (`set_params(s)` runs before
/// initialization), as an importer's wrapper does.
const PRELUDE: &str = r#"
import struct, sys, math
from fmpy import read_model_description, extract
from fmpy.fmi1 import FMICallException
class Instance:
    def __init__(self, path, name, unzipped, md, set_params=None):
        self.v3 = md.fmiVersion.startswith('3')
        if self.v3:
            from fmpy.fmi3 import FMU3Slave as Slave
        else:
            from fmpy.fmi2 import FMU2Slave as Slave
        self.s = Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier='recd_damper', instanceName=name)
        self.s.instantiate()
        if not self.v3:
            self.s.setupExperiment(startTime=0.0)
        if set_params: set_params(self)
        if self.v3:
            self.s.enterInitializationMode(startTime=0.0)
        else:
            self.s.enterInitializationMode()
        self.s.exitInitializationMode()
    def set_real(self, vr, v): (self.s.setFloat64 if self.v3 else self.s.setReal)(vr, v)
    def get_real(self, vr): return (self.s.getFloat64 if self.v3 else self.s.getReal)(vr)
    def set_int(self, vr, v): (self.s.setInt32 if self.v3 else self.s.setInteger)(vr, v)
    def get_int(self, vr): return (self.s.getInt32 if self.v3 else self.s.getInteger)(vr)
    def step(self, t, h): self.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    def end(self): self.s.terminate(); self.s.freeInstance()
md = read_model_description(sys.argv[1])
vr = {v.name: v.valueReference for v in md.modelVariables}
unzipped = extract(sys.argv[1])
def open_fmu(name, set_params=None): return Instance(sys.argv[1], name, unzipped, md, set_params)
"#;

/// Runs `code` (after [`PRELUDE`]) with FMPy on `args` (the FMU first); returns its stdout.
fn fmpy(code: &str, args: &[&str]) -> String {
    let o = Command::new(python())
        .args(["-c", &format!("{PRELUDE}{code}")])
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        o.status.success(),
        "FMPy: {}\n{}",
        stderr(&o),
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn fmpy_validates_the_fmu() {
    for version in VERSIONS {
        let out = fmpy(
            "from fmpy.validation import validate_fmu\n\
             for p in validate_fmu(sys.argv[1]): print('PROBLEM', p)\n\
             print(md.fmiVersion, md.coSimulation.modelIdentifier, len(md.modelVariables))\n\
             units = {v.name: v.unit for v in md.modelVariables}\n\
             print(units['damper_force'], units['piston_velocity'], units['rec.r_i_ohm'])\n",
            &[s(fmu(version))],
        );
        assert!(!out.contains("PROBLEM"), "FMI {version}: {out}");
        let lines: Vec<&str> = out.lines().collect();
        assert!(
            lines[0].starts_with(&format!("{version}.0 recd_damper ")),
            "{out}"
        );
        assert_eq!(lines[1], "N m/s Ohm", "{out}");
    }
}

/// Every function `fmi2Functions.h` / `fmi3Functions.h` declares (the headers FMPy ships, the
/// standard's own: 44 and 75 functions) is a symbol of the FMU's library, as the importer's
/// `dlsym` finds it in the binary of each archive.
#[test]
fn every_function_of_the_standard_is_exported() {
    let code = r#"
import ctypes, os, re, fmpy
v = md.fmiVersion[0]
lib = ctypes.CDLL(os.path.join(unzipped, 'binaries', 'x86_64-linux' if v == '3' else 'linux64', 'recd_damper.so'))
header = open(os.path.join(os.path.dirname(fmpy.__file__), 'c-code', 'fmi%sFunctions.h' % v)).read()
names = re.findall(r'^#define (fmi%s[A-Za-z0-9]+) +fmi%sFullName' % (v, v), header, re.M)
print(len(names))
for n in names:
    if not hasattr(lib, n): print('MISSING', n)
"#;
    for (version, count) in [(2, 44), (3, 75)] {
        let out = fmpy(code, &[s(fmu(version))]);
        assert!(!out.contains("MISSING"), "FMI {version}: {out}");
        assert_eq!(
            out.lines().next(),
            Some(count.to_string().as_str()),
            "{out}"
        );
    }
}

/// The paper's thermal test stroke (4.5 mm at 15 Hz) sampled at each communication point.
fn stroke(t_s: f64) -> StrokeInput {
    let (a_m, w) = (4.5e-3, 2.0 * std::f64::consts::PI * 15.0);
    StrokeInput {
        piston_position_m: a_m * (w * t_s).sin(),
        piston_velocity_mps: a_m * w * (w * t_s).cos(),
        body_velocity_mps: 0.0,
    }
}

/// The engine's closed loop on the damper alone: `steps` communication steps of `ticks` ms,
/// the inputs set at each; the force at the end of each step.
fn native_forces(steps: u32, ticks: u32) -> Vec<f64> {
    let cfg = ClosedLoopConfig::loopback(models::RoadClass::C, 0.0, 0.0, 1, Controller::Comfort);
    let plant = DamperAlone::new(cfg.params.models.rec, 1e-3, u64::MAX);
    let mut lp = ClosedLoop::with_plant(cfg, plant).expect("loop");
    let mut forces = Vec::new();
    for k in 0..steps {
        let t = f64::from(k * ticks) * 1e-3;
        lp.plant_mut().set_input(stroke(t));
        for _ in 0..ticks {
            lp.tick().expect("tick");
        }
        forces.push(recd_engine::closed_loop::LoopPlant::last_sample(lp.plant()).damper_force_n);
    }
    forces
}

/// FMPy drives instances of the FMU with the inputs of `inputs` (one line of f64 bit patterns
/// `v z` per step) at a step of `h` ms; prints each step's force bits, one line per instance.
/// Instance 0 gets the stroke; the others too with `all`, else they are held still.
const DRIVE: &str = r#"
inputs_file, h_ms, n_instances, who = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
f = lambda bits: struct.unpack('<d', struct.pack('<Q', int(bits)))[0]
bits = lambda x: struct.unpack('<Q', struct.pack('<d', x))[0]
inputs = [tuple(f(b) for b in line.split()) for line in open(inputs_file)]
fmus = [open_fmu('damper%d' % i) for i in range(n_instances)]
traces = [[] for _ in fmus]
for k, (v, z) in enumerate(inputs):
    t = k * h_ms / 1000.0
    for i, s in enumerate(fmus):
        if i == 0 or who == 'all':
            s.set_real([vr['piston_velocity'], vr['piston_position']], [v, z])
        s.step(t, h_ms * 1e-3)
        traces[i].append(bits(s.get_real([vr['damper_force']])[0]))
for s in fmus: s.end()
for tr in traces: print(' '.join(str(b) for b in tr))
"#;

/// Writes the stroke's inputs for `steps` steps of `ticks` ms as bit patterns.
fn inputs_file(name: &str, steps: u32, ticks: u32) -> PathBuf {
    let path = temp_dir("fmu", name).join("inputs.txt");
    let mut text = String::new();
    for k in 0..steps {
        let i = stroke(f64::from(k * ticks) * 1e-3);
        text.push_str(&format!(
            "{} {}\n",
            i.piston_velocity_mps.to_bits(),
            i.piston_position_m.to_bits()
        ));
    }
    std::fs::write(&path, text).expect("inputs");
    path
}

fn parse_traces(out: &str) -> Vec<Vec<f64>> {
    out.lines()
        .map(|l| {
            l.split_whitespace()
                .map(|b| f64::from_bits(b.parse().expect("bits")))
                .collect()
        })
        .collect()
}

/// 0.4 s of the stroke at a 1 ms step and at a 5 ms step (inputs held over 5 ticks), in FMI
/// 3.0 and 2.0: FMPy's force trace is the native one bit for bit, and the damper does damp (the
/// energy-equivalent damping is between open and short circuit).
#[test]
fn a_sine_stroke_gives_the_native_force_trace_bit_for_bit() {
    for version in VERSIONS {
        for (steps, ticks) in [(400u32, 1u32), (80, 5)] {
            let inputs = inputs_file(&format!("sine-{version}-{ticks}"), steps, ticks);
            let out = fmpy(
                DRIVE,
                &[s(fmu(version)), s(&inputs), &ticks.to_string(), "1", "one"],
            );
            let fmu_forces = &parse_traces(&out)[0];
            let native = native_forces(steps, ticks);
            assert_eq!(fmu_forces.len(), native.len());
            let first_difference = fmu_forces
                .iter()
                .zip(&native)
                .position(|(a, b)| a.to_bits() != b.to_bits());
            assert_eq!(first_difference, None, "FMI {version}, step of {ticks} ms");
            let (fv, vv) = (0..steps).fold((0.0, 0.0), |(fv, vv), k| {
                let v = stroke(f64::from(k * ticks) * 1e-3).piston_velocity_mps;
                (fv + native[k as usize] * v, vv + v * v)
            });
            let c = fv / vv;
            assert!(c > 100.0 && c < 3497.0 * 1.05, "{c} N·s/m");
        }
    }
}

/// Two instances in one process: driven together, their steps interleaved, each gives the
/// trace a lone instance gives; with one held still, that one gives no force.
#[test]
fn two_instances_do_not_share_state() {
    let inputs = inputs_file("two", 200, 1);
    let alone = native_forces(200, 1);
    let same = |a: &[f64]| {
        a.iter()
            .zip(&alone)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    };
    for version in VERSIONS {
        let fmu = s(fmu(version));
        let both = parse_traces(&fmpy(DRIVE, &[fmu, s(&inputs), "1", "2", "all"]));
        assert!(same(&both[0]) && same(&both[1]), "FMI {version}");
        let one = parse_traces(&fmpy(DRIVE, &[fmu, s(&inputs), "1", "2", "one"]));
        assert!(same(&one[0]), "FMI {version}");
        assert!(one[1].iter().all(|f| f.abs() < 1e-9), "{:?}", one[1]);
    }
}

/// A fault set through the parameters (`fault.firmware-silent_at`) ends in short circuit on
/// all three phases, the firmware state Fault, with the latency `recd sim --inject
/// firmware-silent@0.3` reports.
#[test]
fn a_fault_parameter_shorts_the_phases_with_recd_sim_s_latency() {
    let code = r#"
def params(s):
    s.set_int([vr['controller']], [2])
    s.set_real([vr['fault.firmware-silent_at']], [0.3])
s = open_fmu('d', params)
s.set_real([vr['piston_velocity']], [0.2])
rl = [vr['load_resistance_a'], vr['load_resistance_b'], vr['load_resistance_c']]
for k in range(400):
    t = k * 1e-3
    s.step(t, 1e-3)
    if t + 1e-3 > 0.3 and all(r == 0.0 for r in s.get_real(rl)):
        # The last tick, integrated with short circuit, began at t.
        print('%.6f' % t); break
s.end()
"#;
    let o = recd(&[
        "sim",
        "--duration",
        "1",
        "--inject",
        "firmware-silent@0.3",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let sim_latency_ms = summary["failsafe_events"][0]["latency_ms"]
        .as_f64()
        .expect("a fail-safe event");
    for version in VERSIONS {
        let out = fmpy(code, &[s(fmu(version))]);
        let t_short: f64 = out
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("never shorted: {out}"));
        let fmu_latency_ms = (t_short - 0.3) * 1e3;
        eprintln!(
            "FMI {version}: latency FMU {fmu_latency_ms:.1} ms, recd sim {sim_latency_ms:.1} ms"
        );
        assert!(
            (fmu_latency_ms - sim_latency_ms).abs() <= 1.0 + 1e-6,
            "FMU {fmu_latency_ms} ms, recd sim {sim_latency_ms} ms"
        );
    }
}

/// Bad calls return an error status with the reason through the logger (FMPy's prints
/// `[ERROR] message`), and the importer's process goes on: an unknown controller, a step of
/// 1.5 ms, a NaN input (after which the firmware has failed safe and stepping goes on).
#[test]
fn bad_input_is_an_error_status_with_a_logged_reason() {
    let code = r#"
def status(call):
    try:
        call(); print('status ok')
    except FMICallException:
        print('status error')
    sys.stdout.flush()
a = open_fmu('a', lambda s: status(lambda: s.set_int([vr['controller']], [7])))
status(lambda: a.step(0.0, 1.5e-3))
b = open_fmu('b')
status(lambda: b.set_real([vr['piston_velocity']], [math.nan]))
status(lambda: b.step(0.0, 1e-3))
print('alive')
"#;
    for version in VERSIONS {
        let out = fmpy(code, &[s(fmu(version))]);
        let statuses: Vec<&str> = out.lines().filter(|l| l.starts_with("status")).collect();
        assert_eq!(
            statuses,
            ["status error", "status error", "status error", "status ok"],
            "FMI {version}: {out}"
        );
        assert!(out.ends_with("alive\n"), "{out}");
        for reason in [
            "`controller` = 7: not a controller (1 comfort, 2 harvest, 3 blend, 4 skyhook)",
            "step of 0.0015 s from t = 0 s: not a whole number of 1 ms ticks",
            "`piston_velocity` = NaN: not a finite number",
        ] {
            assert!(
                out.contains(&format!("[ERROR] {reason}")),
                "{reason}: {out}"
            );
        }
    }
}

/// A quarter car written here in numpy (paper Eqs. 6–7, Table 1's masses and stiffnesses as
/// `recd params` prints them), integrated by RK4 around the FMU at a 1 ms step with the force
/// the FMU returns for each step, over the road `recd sim` drives (ISO C at 35 km/h, seed 1,
/// the same generator): the rms piston speed is within 1% of `recd sim`'s.
#[test]
fn a_numpy_quarter_car_around_the_fmu_matches_recd_sim() {
    let (duration_s, speed_kmh) = (30.0, 35.0);
    let ticks = (duration_s / 1e-3) as usize;
    let params = recd_engine::params::RunParams::default().models;
    let mut road = models::road::RoadGenerator::new(params.road, 1);
    let mut elevation = vec![road.elevation_m()];
    for _ in 0..ticks {
        elevation.push(road.advance(speed_kmh / 3.6 * 1e-3, models::RoadClass::C));
    }
    let road_file = temp_dir("fmu", "road").join("road.txt");
    let text: String = elevation
        .iter()
        .map(|e| format!("{}\n", e.to_bits()))
        .collect();
    std::fs::write(&road_file, text).expect("road");
    let qc = params.quarter_car;
    let code = r#"
import numpy as np
road = np.array([struct.unpack('<d', struct.pack('<Q', int(l)))[0] for l in open(sys.argv[2])])
ms, mu, ks, kt = (float(x) for x in sys.argv[3:7])
h = 1e-3
def deriv(x, zr, f):
    zs, vs, zu, vu = x
    # Eqs. 6-7: the damper force f resists extension (zs - zu growing).
    return np.array([vs, (-ks * (zs - zu) - f) / ms, vu, (ks * (zs - zu) + f - kt * (zu - zr)) / mu])
s = open_fmu('qc', lambda s: s.set_int([vr['controller']], [1]))
x = np.zeros(4)
v_sq = 0.0
for k in range(len(road) - 1):
    s.set_real([vr['piston_velocity'], vr['piston_position'], vr['body_velocity']], [x[1] - x[3], x[0] - x[2], x[1]])
    s.step(k * h, h)
    f = s.get_real([vr['damper_force']])[0]
    r0, r1 = road[k], road[k + 1]
    k1 = deriv(x, r0, f); k2 = deriv(x + h / 2 * k1, (r0 + r1) / 2, f)
    k3 = deriv(x + h / 2 * k2, (r0 + r1) / 2, f); k4 = deriv(x + h * k3, r1, f)
    x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    v_sq += (x[1] - x[3]) ** 2
print(np.sqrt(v_sq / (len(road) - 1)))
s.end()
"#;
    let o = recd(&[
        "sim",
        "--duration",
        "30",
        "--speed",
        "35",
        "--road",
        "C",
        "--seed",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let sim = summary["rms_piston_speed_mps"].as_f64().expect("rms");
    for version in VERSIONS {
        let out = fmpy(
            code,
            &[
                s(fmu(version)),
                s(&road_file),
                &qc.sprung_mass_kg.to_string(),
                &qc.unsprung_mass_kg.to_string(),
                &qc.spring_stiffness_n_per_m.to_string(),
                &qc.tyre_stiffness_n_per_m.to_string(),
            ],
        );
        let numpy: f64 = out.trim().parse().expect("rms piston speed");
        eprintln!(
            "FMI {version}: rms piston speed numpy + FMU {numpy:.5} m/s, recd sim {sim:.5} m/s"
        );
        assert!((numpy / sim - 1.0).abs() < 0.01, "{numpy} vs {sim}");
    }
}

/// The FMU's library needs nothing beyond what every glibc Linux has: the C library, libm, the
/// loader and libgcc_s (`ldd`, from Debian's essential libc-bin, lists what it loads).
#[test]
fn the_library_needs_only_the_system_s_own_libraries() {
    let library = Path::new(env!("CARGO_BIN_EXE_recd")).with_file_name("deps/librecd_fmu.so");
    let o = Command::new("ldd")
        .arg(&library)
        .output()
        .expect("ldd runs");
    assert!(o.status.success(), "ldd: {}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let system = [
        "linux-vdso.so.1",
        "libc.so.6",
        "libm.so.6",
        "libgcc_s.so.1",
        "/lib64/ld-linux-x86-64.so.2",
    ];
    for line in text.lines() {
        let name = line.split_whitespace().next().unwrap_or_default();
        assert!(
            system.contains(&name),
            "{name} is not a system library:\n{text}"
        );
    }
}
