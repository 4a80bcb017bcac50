//! The `recd` command line (docs/contract.md §5.1).

use clap::{Args, Parser, Subcommand};
use firmware::Corner;
use recd_engine::devices::host_node::Controller;
use recd_engine::devices::rig::ProfileSpec;
use recd_engine::spec::sim::{BusArg, DamperChoice, FirmwareSide};
use recd_engine::spec::sweep::{Shard, DEFAULT_MAX_CASES};
use recd_engine::spec::{
    BenchSpec, CalibrateSpec, FirmwareSpec, ReplaySpec, ReportSpec, RigSimSpec, SimSpec,
    SweepMergeSpec, SweepSpec, TestSpec,
};
use std::path::PathBuf;

pub mod value;

/// `--corner`, the damper's corner, as `recd sim`, `firmware`, `bench` and `rig-sim` take it
/// (`recd replay`'s, a candump log's corner with no default, is its own).
#[derive(Debug, Args)]
pub struct CornerArg {
    /// Damper corner 0–3.
    #[arg(long, default_value = "0", value_parser = value::corner)]
    pub corner: Corner,
}

/// `--json`: how a command's report is printed (the binary's, in no spec).
#[derive(Debug, Args)]
pub struct JsonArg {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `--params`, a parameter file (TOML; any subset of `recd params`), as `recd sim`, `firmware`,
/// `bench`, `rig-sim` and `replay` take it; each command that reads only some of its sections
/// says which in its own help (`mut_arg`).
#[derive(Debug, Args)]
pub struct ParamsArg {
    /// Parameter file (TOML; any subset of `recd params`).
    #[arg(long)]
    pub params: Option<PathBuf>,
}

/// `--log`, the run's MCAP log, as `recd sim`, `firmware` and `bench` take it; each says what it
/// logs in its own help (`mut_arg`). `recd replay`'s `--log` is its own: its `log` is the input.
#[derive(Debug, Args)]
pub struct LogArg {
    /// Log the run to this MCAP file.
    #[arg(long)]
    pub log: Option<PathBuf>,
}

/// `--candump`, the run's frames in the `candump -l` format, as `recd sim` and `firmware` take
/// it (`recd bench` has none: its frames are on two buses, and a candump line names one).
#[derive(Debug, Args)]
pub struct CandumpArg {
    /// Log the CAN frames to this file in the `candump -l` format.
    #[arg(long)]
    pub candump: Option<PathBuf>,
}

/// `--live [ADDR:PORT]`, the run served while it runs over the Foxglove WebSocket protocol, as
/// `recd sim`, `bench` and `replay --bus` take it (docs/live.md).
#[derive(Debug, Args)]
pub struct LiveArg {
    /// Serve the run live to Foxglove, Lichtblick or PlotJuggler (Foxglove WebSocket protocol)
    /// on ADDR:PORT; without a value 127.0.0.1:8765 (this machine only). Port 0 picks a free
    /// one; `recd live: serving ws://…` on stderr says which. Messages carry simulated time.
    #[arg(
        long,
        value_name = "ADDR:PORT",
        num_args = 0..=1,
        default_missing_value = recd_engine::live::DEFAULT_ADDR,
        require_equals = false
    )]
    pub live: Option<std::net::SocketAddr>,
}

/// A command's own help for a shared option (`#[command(mut_arg(ID, help(TEXT)))]`), where it
/// says more than the option's group does; as clap makes help of a doc comment, without the
/// final period.
fn help(text: &'static str) -> impl FnOnce(clap::Arg) -> clap::Arg {
    move |arg| arg.help(text)
}

/// recd: hardware-in-the-loop controller and simulator for a regenerative eddy-current damper.
#[derive(Debug, Parser)]
#[command(name = "recd", version, about, long_about = None)]
pub struct Cli {
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
#[allow(clippy::large_enum_variant)] // parsed once per process
pub enum Command {
    /// Simulate the quarter car on an ISO 8608 road or a drive cycle.
    Sim(SimArgs),
    /// Fit the REC damper model to an FE result table.
    Calibrate(CalibrateArgs),
    /// Read a run log; with --verify, re-run the firmware on it and compare bit for bit.
    Replay(ReplayArgs),
    /// Run the firmware core as a Linux process on a CAN interface (a virtual ECU).
    Firmware(FirmwareArgs),
    /// Drive the damper test rig in real time (RIG_SETPOINT) and measure it (RIG_FEEDBACK).
    Bench(BenchArgs),
    /// A simulated rig, REC damper and power stage on the buses (to test the bench over vcan).
    RigSim(RigSimArgs),
    /// Run a grid of `recd sim` cases (or, with `case = "fe"`, of `recd fe` runs over geometry
    /// keys) on all cores into one table; `--shard I/N` (or a Slurm array / Kubernetes Indexed
    /// Job) runs a part of it; `recd sweep merge DIR` joins the parts.
    Sweep(SweepArgs),
    /// Run a test plan: steps (`recd` runs with faults inserted) and checks on their summaries;
    /// writes DIR/junit.xml, DIR/results.json and each step's log (exit 1 when a check fails).
    Test(TestArgs),
    /// One self-contained HTML page: plan verdicts, logged runs' time series and the paper's
    /// figures reproduced from this code (inline SVG; each figure's data as CSV beside it).
    Report(ReportArgs),
    /// Print the default parameters as TOML.
    Params,
    /// Build an FMI 3.0 (or, with --fmi 2, 2.0) co-simulation FMU of the REC damper with its
    /// power stage and firmware (docs/fmu.md), for Simulink, Modelica or Python vehicle models.
    Fmu(FmuArgs),
    /// Compute the damper's FE results with gmsh and GetDP (docs/fe.md): flux linkage over
    /// the piston position, inductance, iron eddy damping over speed, and from them the table
    /// `recd calibrate` reads, fitted and its residuals reported.
    Fe(FeArgs),
    /// Convert a CAN log between formats (docs/vehicle-logs.md): candump, Vector ASC or BLF, MF4
    /// bus logging, or a recd MCAP log in; candump (`.log`), ASC (`.asc`) or MF4 (`.mf4`: CAN bus logging, and an
    /// MCAP log's plant signals with units) out, by the output's name.
    Convert(ConvertArgs),
}

impl Command {
    /// The subcommand's name on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Sim(_) => "sim",
            Self::Calibrate(_) => "calibrate",
            Self::Replay(_) => "replay",
            Self::Firmware(_) => "firmware",
            Self::Bench(_) => "bench",
            Self::RigSim(_) => "rig-sim",
            Self::Sweep(_) => "sweep",
            Self::Test(_) => "test",
            Self::Report(_) => "report",
            Self::Params => "params",
            Self::Fmu(_) => "fmu",
            Self::Fe(_) => "fe",
            Self::Convert(_) => "convert",
        }
    }
}

/// `recd fmu`.
#[derive(Debug, Args)]
pub struct FmuArgs {
    /// The FMU to write (e.g. rec-damper.fmu).
    #[arg(long, value_name = "FILE.fmu")]
    pub out: PathBuf,
    /// The FMI version: 3 (3.0) or 2 (2.0, what most importers still use).
    #[arg(long, default_value = "3", value_parser = value::fmi_version)]
    pub fmi: recd_fmu::description::FmiVersion,
    /// The FMU's shared library (default: `librecd_fmu.so` beside this recd binary or in its
    /// `deps/`, where `cargo build --release` puts it).
    #[arg(long, value_name = "librecd_fmu.so")]
    pub library: Option<PathBuf>,
}

/// `recd report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Plan folders (`recd test --out DIR`: verdicts and logs) and MCAP logs to show.
    #[arg(value_name = "DIR|LOG.mcap")]
    pub inputs: Vec<PathBuf>,
    /// The page to write; the figures' CSVs go to `<stem>-data/` beside it.
    #[arg(long, value_name = "report.html")]
    pub out: PathBuf,
    /// `--json`.
    #[command(flatten)]
    pub output: JsonArg,
}

impl ReportArgs {
    /// The report these flags ask for (`--json` is the binary's).
    pub fn spec(&self) -> ReportSpec {
        ReportSpec {
            inputs: self.inputs.clone(),
            out: self.out.clone(),
        }
    }
}

/// `recd test`.
#[derive(Debug, Args)]
#[command(mut_arg(
    "json",
    help("Print one JSON object (results.json) instead of the table")
))]
pub struct TestArgs {
    /// The plan (TOML: `[[step]]` tables with `run`, options named as the flags, and `checks`).
    #[arg(value_name = "PLAN.toml")]
    pub plan: PathBuf,
    /// Folder for junit.xml, results.json and the steps' logs (default: test-results/PLAN-NAME).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// `--json`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub output: JsonArg,
}

impl TestArgs {
    /// The plan run these flags ask for (`--json` is the binary's: the table as it goes, or
    /// results.json at the end).
    pub fn spec(&self) -> TestSpec {
        TestSpec {
            plan: self.plan.clone(),
            out: self.out.clone(),
        }
    }
}

/// `recd sweep`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// `merge DIR`: join the shard files in DIR into DIR/results.csv.
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    /// The sweep file (TOML: `[sweep]`, `[fixed]`, `[axes]`; see docs/campaigns.md).
    #[arg(required = true, value_name = "SWEEP.toml")]
    pub file: Option<PathBuf>,
    /// The folder for the table (`results.csv`, or `shard-I-of-N.csv` for a shard; an FE
    /// sweep's cases write their tables into `fe/<case id>/` there).
    #[arg(long, required = true, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Run only the cases whose index is I modulo N and write `shard-I-of-N.csv` (default: from
    /// SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX with RECD_SHARDS; else every case).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Worker threads (default: SLURM_CPUS_PER_TASK in a Slurm job, else every core).
    #[arg(long)]
    pub jobs: Option<std::num::NonZeroUsize>,
    /// Refuse a sweep file that makes more cases than this (counted before any is built).
    #[arg(long, default_value_t = DEFAULT_MAX_CASES)]
    pub max_cases: usize,
    /// `--json`.
    #[command(flatten)]
    pub output: JsonArg,
}

impl SweepArgs {
    /// The sweep these flags ask for (`--json` is the binary's); `recd sweep merge`'s is
    /// [`SweepMergeArgs::spec`]. Without `merge`, clap requires the file and `--out`.
    pub fn spec(&self) -> SweepSpec {
        SweepSpec {
            file: self.file.clone().unwrap_or_default(),
            out: self.out.clone().unwrap_or_default(),
            shard: self.shard,
            jobs: self.jobs,
            max_cases: self.max_cases,
        }
    }
}

/// `recd sweep` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum SweepAction {
    /// Join the shard files in DIR into DIR/results.csv (exit 2 on a missing or foreign shard).
    Merge(SweepMergeArgs),
}

/// `recd sweep merge`.
#[derive(Debug, Args)]
pub struct SweepMergeArgs {
    /// The folder holding `shard-I-of-N.csv`.
    pub dir: PathBuf,
    /// The sweep file the shards must have been made from (default: the shards must agree).
    #[arg(long, value_name = "SWEEP.toml")]
    pub sweep: Option<PathBuf>,
    /// Refuse a `--sweep` file that makes more cases than this.
    #[arg(long, default_value_t = DEFAULT_MAX_CASES)]
    pub max_cases: usize,
    /// `--json`.
    #[command(flatten)]
    pub output: JsonArg,
}

impl SweepMergeArgs {
    /// The merge these flags ask for (`--json` is the binary's).
    pub fn spec(&self) -> SweepMergeSpec {
        SweepMergeSpec {
            dir: self.dir.clone(),
            sweep: self.sweep.clone(),
            max_cases: self.max_cases,
        }
    }
}

/// `recd bench`.
#[derive(Debug, Args)]
#[command(
    mut_arg(
        "params",
        help("Parameter file for the quarter car and the road (TOML; any subset of `recd params`)")
    ),
    mut_arg(
        "log",
        help("Log the bench frames (setpoints and host control out; feedback and firmware status in, with their receive times) and the summary to this MCAP file")
    )
)]
pub struct BenchArgs {
    /// The damper's CAN interface (HOST_CONTROL out, FW_STATUS in).
    #[arg(long)]
    pub bus: String,
    /// The rig's CAN interface (default: the damper's).
    #[arg(long)]
    pub rig_bus: Option<String>,
    /// `sine:AMP_MM:FREQ_HZ`, `triangle:AMP_MM:FREQ_HZ` (e.g. the paper's sine:4.5:15), or
    /// `quarter-car[:CLASS[:KMH]]` (true HIL: the quarter car on an ISO 8608 road, default C at
    /// 35 km/h, integrated with the measured damper force; the rig follows its piston).
    #[arg(long)]
    pub profile: ProfileSpec,
    /// `--params`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub params: ParamsArg,
    /// Road seed (quarter-car).
    #[arg(long, default_value_t = BenchSpec::DEFAULT_SEED)]
    pub seed: u64,
    /// Quarter-car: the longest a tick waits for the feedback to its last setpoint before it
    /// integrates with an older force, ms (longer than the 1 ms tick makes ticks late but keeps
    /// the loop's delay at one tick).
    #[arg(long, default_value_t = BenchSpec::DEFAULT_HIL_WAIT_MS, value_parser = value::wait_0_100_ms)]
    pub hil_wait_ms: f64,
    /// Duration including the 0.5 s ramps in and out, s.
    #[arg(long, default_value_t = BenchSpec::DEFAULT_DURATION_S)]
    pub duration: f64,
    /// Controller the firmware is asked for: comfort, harvest, blend:W or skyhook.
    #[arg(long, default_value_t = BenchSpec::DEFAULT_CONTROLLER)]
    pub controller: Controller,
    /// `--corner`.
    #[command(flatten)]
    pub corner: CornerArg,
    /// The longest the rig may move without RIG_FEEDBACK, ms: the bench commands a hold on the
    /// last 1 ms tick before this (and exits 1).
    #[arg(long, default_value_t = BenchSpec::DEFAULT_FEEDBACK_TIMEOUT_MS, value_parser = value::positive)]
    pub feedback_timeout_ms: f64,
    /// Do not ask for SCHED_FIFO (when the rig simulator or firmware share the CPUs).
    #[arg(long)]
    pub no_rt_priority: bool,
    /// Run on the simulation clock with `recd rig-sim` (on a rig bus of its own): each tick ends
    /// with SIM_CLOCK on the rig bus, and the next starts when the rig's feedback is in, so the
    /// run is the same on any machine. Without it the bench paces itself at 1 kHz on the wall
    /// clock, as a real rig needs.
    #[arg(long)]
    pub lockstep: bool,
    /// With --lockstep: a rig that sends no RIG_FEEDBACK for this long (wall time, ms) is lost;
    /// the bench holds it and exits 1.
    #[arg(long, default_value_t = recd_engine::closed_loop::LOCKSTEP_PEER_LOST_MS, value_parser = value::positive)]
    pub rig_lost_ms: f64,
    /// `--log`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub log: LogArg,
    /// `--live`.
    #[command(flatten)]
    pub live: LiveArg,
    /// `--json`.
    #[command(flatten)]
    pub output: JsonArg,
}

impl BenchArgs {
    /// The bench run these flags ask for (`--json` is the binary's: how the report is printed).
    pub fn spec(&self) -> BenchSpec {
        BenchSpec {
            bus: self.bus.clone(),
            rig_bus: self.rig_bus.clone(),
            profile: self.profile.clone(),
            params: self.params.params.clone(),
            seed: self.seed,
            hil_wait_ms: self.hil_wait_ms,
            duration: self.duration,
            controller: self.controller,
            corner: self.corner.corner,
            feedback_timeout_ms: self.feedback_timeout_ms,
            no_rt_priority: self.no_rt_priority,
            lockstep: self.lockstep,
            rig_lost_ms: self.rig_lost_ms,
            log: self.log.log.clone(),
            live: self.live.live,
        }
    }
}

/// `recd rig-sim`.
#[derive(Debug, Args)]
#[command(mut_arg(
    "params",
    help("Parameter file (the `[rec]` section sets the simulated damper)")
))]
pub struct RigSimArgs {
    /// The damper's CAN interface (the simulated power stage talks to the firmware there).
    #[arg(long)]
    pub bus: String,
    /// The rig's CAN interface (default: the damper's).
    #[arg(long)]
    pub rig_bus: Option<String>,
    /// `--corner`.
    #[command(flatten)]
    pub corner: CornerArg,
    /// `--params`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub params: ParamsArg,
    /// Lockstep (a bench that sends SIM_CLOCK): how long the stage waits (wall time) for each
    /// tick's LOAD_COMMAND before the tick counts as missed, ms.
    #[arg(long, default_value_t = recd_engine::closed_loop::LOCKSTEP_COMMAND_WAIT_MS, value_parser = value::positive)]
    pub command_wait_ms: f64,
    /// Lockstep: a bench that sends no SIM_CLOCK for this long (wall time, ms) is gone; the rig
    /// then waits for the next bench.
    #[arg(long, default_value_t = recd_engine::closed_loop::LOCKSTEP_PEER_LOST_MS, value_parser = value::positive)]
    pub host_lost_ms: f64,
}

impl RigSimArgs {
    /// The server these flags ask for.
    pub fn spec(&self) -> RigSimSpec {
        RigSimSpec {
            bus: self.bus.clone(),
            rig_bus: self.rig_bus.clone(),
            corner: self.corner.corner,
            params: self.params.params.clone(),
            command_wait_ms: self.command_wait_ms,
            host_lost_ms: self.host_lost_ms,
        }
    }
}

/// `recd firmware`.
#[derive(Debug, Args)]
#[command(
    mut_arg("json", help("Print the exit summary as JSON")),
    mut_arg(
        "params",
        help("Parameter file (the `[rec]`, `[hydraulic]` and `[firmware]` sections are used)")
    ),
    mut_arg(
        "log",
        help("Log frames in and out (with the firmware's clock), state transitions with their reasons, the parameters and the exit summary to this MCAP file (`recd replay --verify` re-runs it)")
    ),
    mut_arg(
        "candump",
        help("Log the frames in and out to this file in the `candump -l` format")
    )
)]
pub struct FirmwareArgs {
    /// CAN interface (e.g. vcan0, can0).
    #[arg(long)]
    pub bus: String,
    /// `--corner`.
    #[command(flatten)]
    pub corner: CornerArg,
    /// `--params`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub params: ParamsArg,
    /// Tick on a lockstep host's simulation clock (SIM_CLOCK), for good. Without it the firmware
    /// ticks on the stage's samples (PHASE_CURRENT) in real time, as on a bench, and counts and
    /// ignores any SIM_CLOCK: no frame switches a running firmware's clock.
    #[arg(long)]
    pub lockstep: bool,
    /// Real time: tick on the firmware's own clock when no sample (PHASE_CURRENT) arrived for
    /// this long, ms.
    #[arg(long, default_value_t = FirmwareSpec::DEFAULT_SAMPLE_TIMEOUT_MS, value_parser = value::positive)]
    pub sample_timeout_ms: f64,
    /// Lockstep: a host that sends no SIM_CLOCK for this long (wall time, ms) is gone for good:
    /// the firmware faults (`clock_lost`, short circuit) and the simulation ends.
    #[arg(long, default_value_t = recd_engine::closed_loop::LOCKSTEP_PEER_LOST_MS, value_parser = value::positive)]
    pub host_lost_ms: f64,
    /// Serve one lockstep run, then exit: status 0 when the host ends it, 1 when the host is
    /// lost (see --host-lost-ms).
    #[arg(long, requires = "lockstep")]
    pub once: bool,
    /// `--log`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub log: LogArg,
    /// `--candump`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub candump: CandumpArg,
    /// `--json`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub output: JsonArg,
}

impl FirmwareArgs {
    /// The process these flags ask for (`--json` is the binary's).
    pub fn spec(&self) -> FirmwareSpec {
        FirmwareSpec {
            bus: self.bus.clone(),
            corner: self.corner.corner,
            params: self.params.params.clone(),
            lockstep: self.lockstep,
            sample_timeout_ms: self.sample_timeout_ms,
            host_lost_ms: self.host_lost_ms,
            once: self.once,
            log: self.log.log.clone(),
            candump: self.candump.candump.clone(),
        }
    }
}

/// `recd sim`.
#[derive(Debug, Args)]
#[command(
    mut_arg("corner", help("Damper corner 0–3 (offsets the CAN identifiers)")),
    mut_arg(
        "json",
        help("Print one JSON object (docs/contract.md §5.3) instead of the text summary")
    ),
    mut_arg(
        "log",
        help("Log the run to this MCAP file (frames both ways, plant state, firmware status, parameters, summary)")
    )
)]
pub struct SimArgs {
    /// ISO 8608 road class, A..H.
    #[arg(long, default_value = "C", value_parser = value::road)]
    pub road: models::RoadClass,
    /// Constant vehicle speed, km/h (conflicts with --cycle).
    #[arg(long, conflicts_with = "cycle", value_parser = value::speed_kmh)]
    pub speed: Option<f64>,
    /// Drive cycle: `nedc`, `wltc` (class 3b; also `wltc3a`, `wltc2`, `wltc1`), the EPA's
    /// `udds`, `ftp75`, `hwfet`, a CSV file
    /// with `time_s,speed_kmh[,road_class]`, or a vehicle log (candump `.log`, Vector `.asc` or
    /// `.blf`, MF4 bus logging) with --dbc and --speed-signal.
    #[arg(long)]
    pub cycle: Option<String>,
    /// The vehicle's DBC, to decode a vehicle log given as --cycle.
    #[arg(long, requires = "cycle", requires = "speed_signal")]
    pub dbc: Option<PathBuf>,
    /// The vehicle-speed signal of the log, `MESSAGE.SIGNAL` of the DBC (unit km/h, m/s or mph).
    #[arg(long, value_name = "MESSAGE.SIGNAL", requires = "dbc")]
    pub speed_signal: Option<String>,
    /// The longest gap between speed samples of a vehicle log, s (default 1): a longer one is an
    /// error naming its time.
    #[arg(long, value_name = "SECONDS", requires = "dbc", value_parser = value::positive)]
    pub max_gap: Option<f64>,
    /// A road-class signal of the vehicle log, `MESSAGE.SIGNAL`: the ISO 8608 class as its
    /// index (0 = A … 7 = H), held from each sample to the next (before the first: --road).
    #[arg(long, value_name = "MESSAGE.SIGNAL", requires = "dbc")]
    pub road_class_signal: Option<String>,
    /// A measured body-acceleration signal of the vehicle log, `MESSAGE.SIGNAL` (m/s^2 or g):
    /// its ISO 2631 weighted rms is reported beside the simulated one.
    #[arg(long, value_name = "MESSAGE.SIGNAL", requires = "dbc")]
    pub body_accel_signal: Option<String>,
    /// Simulated duration, s (default: 60 s, or one pass of the cycle).
    #[arg(long, value_parser = value::duration_s)]
    pub duration: Option<f64>,
    /// Damper: `rec` (the REC damper under the firmware, over the loopback bus), `hydraulic`
    /// (the paper's reference) or `passive:C` (C in N·s/m).
    #[arg(long, default_value = "rec")]
    pub damper: DamperChoice,
    /// Controller for the REC damper: `comfort`, `harvest`, `blend:W` (0 ≤ W ≤ 1) or `skyhook`.
    #[arg(long, default_value = "comfort")]
    pub controller: Controller,
    /// `--corner`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub corner: CornerArg,
    /// Bus: `loopback` (in-process) or a SocketCAN interface such as `vcan0`.
    #[arg(long, default_value = "loopback")]
    pub bus: BusArg,
    /// With a SocketCAN bus: run the firmware in this process (`internal`) or expect a
    /// `recd firmware` process on the bus (`external`).
    #[arg(long, default_value_t = FirmwareSide::Internal, value_parser = value::firmware_side)]
    pub firmware: FirmwareSide,
    /// With a SocketCAN bus: how long to wait (wall time) for each tick's LOAD_COMMAND before the
    /// tick counts as missed, ms (lockstep; after three misses in a row the host stops waiting
    /// until a command arrives again). The simulation waits meanwhile: a firmware that stalls for
    /// less than this changes nothing.
    #[arg(long, default_value_t = recd_engine::closed_loop::LOCKSTEP_COMMAND_WAIT_MS, value_parser = value::positive)]
    pub command_wait_ms: f64,
    /// Pace the loop at the tick rate on the wall clock (absolute deadlines) instead of running
    /// as fast as possible; over SocketCAN the host then never waits for a LOAD_COMMAND past the
    /// end of its tick.
    #[arg(long)]
    pub realtime: bool,
    /// With --realtime: do not ask for SCHED_FIFO (e.g. when the firmware process shares the
    /// CPUs and must not be starved); memory is still locked.
    #[arg(long)]
    pub no_rt_priority: bool,
    /// Inject a fault: `KIND@SECONDS` with KIND one of firmware-silent, sensor-silent,
    /// host-silent, crc, counter, overvoltage, overtemp, saturated, bus-off. Repeatable.
    #[arg(long = "inject", value_name = "FAULT@SECONDS")]
    pub inject: Vec<recd_engine::devices::inject::Injection>,
    /// Road seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// `--params`.
    #[command(flatten)]
    pub params: ParamsArg,
    /// `--log`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub log: LogArg,
    /// `--candump`.
    #[command(flatten)]
    pub candump: CandumpArg,
    /// Log the run as ASAM MDF 4 (asammdf, CANape): the frames as CAN bus logging and the
    /// plant's signals with units (docs/vehicle-logs.md); written when the run ends.
    #[arg(long, value_name = "FILE.mf4")]
    pub mf4: Option<PathBuf>,
    /// `--live`.
    #[command(flatten)]
    pub live: LiveArg,
    /// `--json`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub output: JsonArg,
}

impl SimArgs {
    /// The run these flags ask for (`--json` is the binary's: how the summary is printed).
    pub fn spec(&self) -> SimSpec {
        SimSpec {
            road: self.road,
            speed: self.speed,
            cycle: self.cycle.clone(),
            dbc: self.dbc.clone(),
            speed_signal: self.speed_signal.clone(),
            max_gap: self.max_gap,
            road_class_signal: self.road_class_signal.clone(),
            body_accel_signal: self.body_accel_signal.clone(),
            duration: self.duration,
            damper: self.damper,
            controller: self.controller,
            corner: self.corner.corner,
            bus: self.bus.clone(),
            firmware: self.firmware,
            command_wait_ms: self.command_wait_ms,
            realtime: self.realtime,
            no_rt_priority: self.no_rt_priority,
            inject: self.inject.clone(),
            seed: self.seed,
            params: self.params.params.clone(),
            log: self.log.log.clone(),
            candump: self.candump.candump.clone(),
            mf4: self.mf4.clone(),
            live: self.live.live,
        }
    }
}

/// `recd replay`.
#[derive(Debug, Args)]
#[command(mut_arg(
    "params",
    help("Firmware parameters for the re-run (default: those the log carries; a candump log carries none, so the defaults)")
))]
pub struct ReplayArgs {
    /// The log: an MCAP file from `--log` (complete or cut short) or a `candump -l` file.
    pub log: PathBuf,
    /// Re-run the firmware core on the logged inbound frames with the logged clock and compare
    /// its outbound frames bit for bit with the log (exit 1 on any mismatch).
    #[arg(long)]
    pub verify: bool,
    /// `--params`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub params: ParamsArg,
    /// Play the logged inbound frames onto this CAN interface (to a `recd firmware` there),
    /// record what comes back and compare it like --verify.
    #[arg(long)]
    pub bus: Option<String>,
    /// Re-run on the firmware's Cortex-M4F build instead, in qemu's mps2-an386 (implies
    /// --verify): ELF is `firmware/cortex-m4`'s `replay` binary
    /// (`cargo build --release --features sim-clock --target thumbv7em-none-eabihf
    /// --manifest-path firmware/cortex-m4/Cargo.toml`, then
    /// `firmware/cortex-m4/target/thumbv7em-none-eabihf/release/replay`). Adds the binary's
    /// flash, RAM, stack high-water mark and instructions per tick to the report. The ELF gets
    /// no path to this machine but the emulated board's UART (no semihosting, no network).
    #[arg(long, value_name = "ELF", conflicts_with = "bus")]
    pub m4: Option<PathBuf>,
    /// With --bus: keep the log's original timing (absolute deadlines) instead of lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// With --bus, lockstep: how long to wait (wall time) for a tick's frames, ms.
    #[arg(long, default_value_t = recd_engine::closed_loop::LOCKSTEP_COMMAND_WAIT_MS, value_parser = value::positive)]
    pub wait_ms: f64,
    /// Corner of a candump log (default: taken from its LOAD_COMMAND identifiers).
    #[arg(long, value_parser = value::corner)]
    pub corner: Option<Corner>,
    /// Log the re-run (frames in and out, parameters, report) to this MCAP file; it replays
    /// like any other log.
    #[arg(long = "log", id = "out_log", value_name = "FILE.mcap")]
    pub out_log: Option<PathBuf>,
    /// Mismatches to print.
    #[arg(long, default_value_t = 10)]
    pub show: usize,
    /// `--live` (with --bus: the re-run's frames, parameters and report).
    #[command(flatten)]
    pub live: LiveArg,
    /// `--json`.
    #[command(flatten)]
    pub output: JsonArg,
}

impl ReplayArgs {
    /// The replay these flags ask for (`--json` is the binary's: how the report is printed;
    /// `--log` is the spec's `out-log`).
    pub fn spec(&self) -> ReplaySpec {
        ReplaySpec {
            log: self.log.clone(),
            verify: self.verify,
            params: self.params.params.clone(),
            bus: self.bus.clone(),
            m4: self.m4.clone(),
            realtime: self.realtime,
            wait_ms: self.wait_ms,
            corner: self.corner,
            out_log: self.out_log.clone(),
            show: self.show,
            live: self.live.live,
        }
    }
}

/// The long flag (without `--`) of a spec's field ([`recd_engine::spec::SpecError::field`]): the
/// field's own name, but for the replay's `out-log`, which is `--log` (the replay's `log` is
/// its positional input).
pub fn flag_of(field: &'static str) -> &'static str {
    match field {
        "out-log" => "log",
        other => other,
    }
}

/// `recd calibrate`.
#[derive(Debug, Args)]
#[command(mut_arg("json", help("Print one JSON object instead of the text report")))]
pub struct CalibrateArgs {
    /// FE result table (CSV): `load_resistance_ohm,damping_ns_per_m[,load_power_w]` or
    /// `velocity_mps,force_n,load_resistance_ohm`.
    pub file: PathBuf,
    /// Write the calibrated `[rec]` parameters here (readable by `recd sim --params`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// `--json`, with this command's help (`mut_arg` above).
    #[command(flatten)]
    pub output: JsonArg,
    /// Frequency of the FE sinusoidal test, Hz.
    #[arg(long, default_value_t = CalibrateSpec::DEFAULT_FREQUENCY_HZ, value_parser = value::positive)]
    pub frequency_hz: f64,
    /// Displacement amplitude of the FE sinusoidal test, mm.
    #[arg(long, default_value_t = CalibrateSpec::DEFAULT_AMPLITUDE_MM, value_parser = value::positive)]
    pub amplitude_mm: f64,
    /// Pole pitch to write with the parameters, mm.
    #[arg(long, default_value_t = CalibrateSpec::DEFAULT_POLE_PITCH_MM, value_parser = value::positive)]
    pub pole_pitch_mm: f64,
}

impl CalibrateArgs {
    /// The fit these flags ask for (`--json` is the binary's).
    pub fn spec(&self) -> CalibrateSpec {
        CalibrateSpec {
            file: self.file.clone(),
            out: self.out.clone(),
            frequency_hz: self.frequency_hz,
            amplitude_mm: self.amplitude_mm,
            pole_pitch_mm: self.pole_pitch_mm,
        }
    }
}

mod convert;
mod fe;
pub use convert::ConvertArgs;
pub use fe::FeArgs;

#[cfg(test)]
mod tests;
