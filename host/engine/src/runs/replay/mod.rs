//! `recd replay`: reads a run log (MCAP, complete or cut short by a crash; or `candump -l`), and
//! with `--verify` re-runs the firmware core on the logged inbound frames with the logged clock,
//! comparing its outbound frames bit for bit with the log: the regression check for firmware
//! changes, and for configuration changes (`--params`).
//!
//! The logged clock is the tick time of each frame (`log_time` in MCAP; the candump timestamp
//! relative to the first frame). Frames are grouped by tick; each tick is one `Firmware::step`.
//! A candump log has no direction: frames are sorted by kind (PHASE_*, HOST_CONTROL,
//! STAGE_STATUS in; LOAD_COMMAND, FW_STATUS out) for the log's corner, others are ignored.
//!
//! A log is someone else's file: it is read through the bounded readers of `recd_log` (see
//! `mcap_stream::read` and `candump`), the frames held are bounded ([`MAX_HELD_FRAMES`],
//! [`MAX_HELD_TICKS`]), the parameters message is at most [`MAX_PARAMS_BYTES`], and a file that
//! is malformed (not one that is only cut short) is bad input, exit 2 with the reason. `--log`
//! never names the log being replayed (the same file by any path or link).
//!
//! It runs a [`ReplayPlan`] (a [`crate::spec::ReplaySpec`] resolved) and reads nothing else of
//! what it was asked.

mod bus;
mod report;
mod stream;
mod ticks;
mod verdict;

pub use report::command;
pub use ticks::{Ticks, MAX_HELD_FRAMES, MAX_HELD_TICKS};
pub use verdict::{signal_diff, Mismatch};
use verdict::{Compare, Verdict};

use crate::error::HostError;
use crate::log::mcap_stream::Event;
use crate::log::{ros1, topics, Backpressure, Dir, LogSink};
use crate::params::RunParams;
use crate::progress::{Progress, CHECK_MASK};
use crate::spec::replay::{ParamsFile, Rerun};
use crate::spec::ReplayPlan;
use firmware::protocol::Kind;
use firmware::{Corner, Firmware, Frame};
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender, SyncSender};
use std::time::Instant;

/// What a log holds.
#[derive(Debug, Clone, PartialEq)]
pub struct LogContents {
    /// `mcap` or `candump`.
    pub format: &'static str,
    /// Messages (MCAP) or lines (candump) read.
    pub messages: u64,
    /// Why reading stopped early (a truncated file), if it did.
    pub truncated: Option<String>,
    /// The frames, grouped by tick.
    pub ticks: Ticks,
    /// `/run/params`, if present.
    pub params: Option<serde_json::Value>,
    /// Wall clock of the last message recovered, ns since the Unix epoch (MCAP only).
    pub last_publish_ns: Option<u64>,
    /// Largest log time, µs.
    pub last_log_time_us: u64,
    /// MCAP chunks of channels not needed left undecoded (see [`read_mcap`]).
    pub chunks_skipped: u64,
    /// Frames into the firmware (with a direction, for the log's corner).
    pub frames_in: u64,
    /// Frames out of the firmware.
    pub frames_out: u64,
    /// Whether the frames are kept in `ticks`, or only counted (a report without a re-run).
    pub keep_ticks: bool,
    /// `/run/params` came after a frame.
    pub params_after_frames: bool,
    /// The first message that is not what its channel carries (a frame that is not a CAN frame,
    /// parameters too long or not JSON): the log is refused.
    pub malformed: Option<String>,
}

/// Longest `/run/params` message read (a `recd` log's is a few kB): parsed JSON takes several
/// times its text, so a hostile one cannot take more than a few MB.
pub const MAX_PARAMS_BYTES: usize = 1 << 20;

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn bad_log(path: &Path, why: String) -> HostError {
    HostError::BadValue {
        option: "LOG",
        why: format!("{}: {why}", path.display()),
    }
}

fn direction(frame: &Frame, corner: Corner) -> Option<Dir> {
    match Kind::from_id(frame.id, corner)? {
        k if k.firmware_input() => Some(Dir::HostToFirmware),
        k if k.firmware_output() => Some(Dir::FirmwareToHost),
        _ => None,
    }
}

/// Reads a candump log for `corner` (None: from the first LOAD_COMMAND identifier, else 0), a
/// line at a time: the corner in a first pass (to the first LOAD_COMMAND), the frames in a
/// second, so only the frames of the corner are held (at most [`MAX_HELD_FRAMES`]).
pub fn read_candump(
    path: &Path,
    corner: Option<Corner>,
) -> Result<(LogContents, Corner), HostError> {
    let open = || -> Result<_, HostError> {
        let file = std::fs::File::open(path).map_err(|source| HostError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(crate::log::candump::Reader::new(
            path,
            std::io::BufReader::with_capacity(64 << 10, file),
        ))
    };
    let corner = match corner {
        Some(c) => c,
        None => {
            let mut found = None;
            for line in open()? {
                let (_, f) = line?;
                if (0x100..=0x103).contains(&f.id.raw()) {
                    found = Corner::new((f.id.raw() - 0x100) as u8);
                    break;
                }
            }
            found.unwrap_or_default()
        }
    };
    let mut lines = open()?;
    let mut t0 = None;
    let mut messages = 0u64;
    let mut ticks = Ticks::default();
    let mut last = 0;
    for line in lines.by_ref() {
        let (t, frame) = line?;
        messages += 1;
        let t0 = *t0.get_or_insert(t);
        if let Some(dir) = direction(&frame, corner) {
            last = t.saturating_sub(t0);
            ticks.push(last, dir, frame);
        }
    }
    if ticks.full() {
        return Err(too_many_frames(path));
    }
    ticks.finish();
    Ok((
        LogContents {
            format: "candump",
            messages,
            truncated: None,
            frames_in: ticks.inbound_count() as u64,
            frames_out: ticks.outbound_count() as u64,
            keep_ticks: true,
            params_after_frames: false,
            ticks,
            chunks_skipped: 0,
            params: None,
            last_publish_ns: None,
            last_log_time_us: last,
            malformed: None,
        },
        corner,
    ))
}

/// A log whose frames would go past what a whole-file read holds.
fn too_many_frames(path: &Path) -> HostError {
    bad_log(path, held_limit())
}

/// Why a log is refused for [`MAX_HELD_FRAMES`] or [`MAX_HELD_TICKS`].
fn held_limit() -> String {
    format!(
        "more than {MAX_HELD_FRAMES} frames or {MAX_HELD_TICKS} ticks to hold: a replay that reads the log whole (--bus, --m4, a candump log, ticks out of time order, parameters after the first frame) or a single tick holds at most that many"
    )
}

/// What a channel of a log carries, for the replay.
#[derive(Debug, Clone, Copy, PartialEq)]
enum ChannelUse {
    Frames(Dir),
    Params,
    Other,
}

impl ChannelUse {
    /// The class code the streaming reader carries for a channel (0: not declared).
    fn class(self) -> u8 {
        match self {
            ChannelUse::Frames(Dir::HostToFirmware) => 1,
            ChannelUse::Frames(Dir::FirmwareToHost) => 2,
            ChannelUse::Params => 3,
            ChannelUse::Other => 4,
        }
    }

    fn of_class(class: u8) -> Option<Self> {
        match class {
            1 => Some(ChannelUse::Frames(Dir::HostToFirmware)),
            2 => Some(ChannelUse::Frames(Dir::FirmwareToHost)),
            3 => Some(ChannelUse::Params),
            4 => Some(ChannelUse::Other),
            _ => None,
        }
    }
}

/// A chunk's messages as a decompression thread reads them for [`stream::verify_streaming`]: what
/// [`LogContents::take_message`] makes of them, or `None` (the reading thread then takes the
/// records one by one) for a record other than a Message, a channel not declared before the
/// chunk, or more than one `/run/params`.
fn digest_chunk(classes: &crate::log::mcap_stream::Classes, records: &[u8]) -> Option<LogContents> {
    let mut c = empty_mcap_contents(true);
    // A frame message is 42 bytes; most of a frames chunk is frames.
    let frames = records.len() / 42;
    c.ticks.inbound.reserve(frames * 2 / 3);
    c.ticks.outbound.reserve(frames / 3);
    c.ticks.spans.reserve(frames / 3);
    for m in crate::log::mcap_stream::chunk_messages(records) {
        let m = m.ok()?;
        let usage = ChannelUse::of_class(*classes.get(usize::from(m.channel_id))?)?;
        if usage == ChannelUse::Params && c.params.is_some() {
            return None;
        }
        c.take_message(usage, m.log_time_ns, m.publish_time_ns, m.data);
    }
    Some(c)
}

fn channel_use(topic: &str) -> ChannelUse {
    match topic {
        t if t == topics::HOST_TO_FIRMWARE.name => ChannelUse::Frames(Dir::HostToFirmware),
        t if t == topics::FIRMWARE_TO_HOST.name => ChannelUse::Frames(Dir::FirmwareToHost),
        t if t == topics::RUN_PARAMS.name => ChannelUse::Params,
        _ => ChannelUse::Other,
    }
}

fn empty_mcap_contents(keep_ticks: bool) -> LogContents {
    LogContents {
        format: "mcap",
        messages: 0,
        truncated: None,
        ticks: Ticks::default(),
        chunks_skipped: 0,
        params: None,
        last_publish_ns: None,
        last_log_time_us: 0,
        frames_in: 0,
        frames_out: 0,
        keep_ticks,
        params_after_frames: false,
        malformed: None,
    }
}

impl LogContents {
    fn take_message(&mut self, usage: ChannelUse, log_time_ns: u64, publish_ns: u64, data: &[u8]) {
        self.messages += 1;
        self.last_publish_ns = Some(
            self.last_publish_ns
                .map_or(publish_ns, |p| p.max(publish_ns)),
        );
        let t_us = log_time_ns / 1000;
        self.last_log_time_us = self.last_log_time_us.max(t_us);
        match usage {
            ChannelUse::Frames(dir) => {
                let Some(frame) = ros1::parse_can_frame(data) else {
                    self.malformed.get_or_insert_with(|| {
                        format!(
                            "a frame message at log time {log_time_ns} ns is not a CAN frame (11 bytes: an 11-bit identifier, a DLC of 0-8, 8 data bytes)"
                        )
                    });
                    return;
                };
                match dir {
                    Dir::HostToFirmware => self.frames_in += 1,
                    Dir::FirmwareToHost => self.frames_out += 1,
                }
                if self.keep_ticks {
                    self.ticks.push(t_us, dir, frame);
                }
            }
            ChannelUse::Params if data.len() > MAX_PARAMS_BYTES => {
                self.malformed.get_or_insert_with(|| {
                    format!(
                        "the {} message at log time {log_time_ns} ns is {} bytes, more than the {MAX_PARAMS_BYTES} read",
                        topics::RUN_PARAMS.name,
                        data.len()
                    )
                });
            }
            ChannelUse::Params => {
                self.params_after_frames |= self.frames_in + self.frames_out > 0;
                self.params = serde_json::from_slice(data).ok();
            }
            ChannelUse::Other => {}
        }
    }
}

/// Why an MCAP log could not be read.
#[derive(Debug)]
pub enum ReadFailure {
    /// The file could not be opened.
    Io(std::io::Error),
    /// Not MCAP, malformed, an unsupported compression, or more than a whole-file read holds:
    /// why.
    Bad(String),
}

/// Why the MCAP reader refused a file, for the message.
fn refused(e: &crate::log::mcap_stream::McapReadError) -> String {
    use crate::log::mcap_stream::McapReadError;
    match e {
        McapReadError::NotMcap => format!("not a readable MCAP file: {e}"),
        McapReadError::Malformed(_) => format!("malformed MCAP: {e}"),
        McapReadError::Unsupported(_) | McapReadError::Io(_) => e.to_string(),
    }
}

/// Reads an MCAP log, stopping (and saying why) at a truncated end, through the streaming
/// reader of [`crate::log::mcap_stream`] (the file is never held whole; zstd and uncompressed
/// chunks, what `recd` writes: another compression is refused, naming it).
///
/// `frames_only`: leave the chunks of bulk channels (the plant state) undecoded where the log's
/// layout allows, and keep the frames grouped by tick (what `--verify` and `--bus` need is the
/// frames and the parameters); else every message is decoded and the frames only counted.
pub fn read_mcap(path: &Path, frames_only: bool) -> Result<LogContents, ReadFailure> {
    let file = std::fs::File::open(path).map_err(ReadFailure::Io)?;
    let mut out = empty_mcap_contents(frames_only);
    let mut uses: Vec<ChannelUse> = Vec::new();
    let src = std::io::BufReader::with_capacity(64 << 10, file);
    let skip = move |topic: &str| {
        frames_only
            && !matches!(
                channel_use(topic),
                ChannelUse::Frames(_) | ChannelUse::Params
            )
    };
    let end = crate::log::mcap_stream::read_messages_from(src, skip, |e| match e {
        Event::Channel { id, topic } => {
            let id = usize::from(id);
            if uses.len() <= id {
                uses.resize(id + 1, ChannelUse::Other);
            }
            uses[id] = channel_use(topic);
        }
        Event::Message(m) => {
            if out.malformed.is_some() {
                return;
            }
            let usage = uses
                .get(usize::from(m.channel_id))
                .copied()
                .unwrap_or(ChannelUse::Other);
            out.take_message(usage, m.log_time_ns, m.publish_time_ns, m.data);
        }
    })
    .map_err(|e| ReadFailure::Bad(refused(&e)))?;
    if let Some(why) = out.malformed.take() {
        return Err(ReadFailure::Bad(format!("malformed log: {why}")));
    }
    if out.ticks.full() {
        return Err(ReadFailure::Bad(held_limit()));
    }
    out.truncated = end.truncated;
    out.chunks_skipped = end.chunks_skipped;
    out.ticks.finish();
    Ok(out)
}

/// The report of `recd replay`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReplaySummary {
    /// The log file.
    pub log: String,
    /// `mcap` or `candump`.
    pub format: String,
    /// Messages (MCAP) or lines (candump) recovered. With `--verify` or `--bus`, the chunks of
    /// the plant state are not decoded (see `chunks_skipped`) and their messages not counted.
    pub messages_recovered: u64,
    /// MCAP chunks left undecoded because the re-run does not need them.
    pub chunks_skipped: u64,
    /// Why reading stopped early, or null for a complete file.
    pub truncated: Option<String>,
    /// Simulated time the log covers, s.
    pub sim_time_s: f64,
    /// Wall clock of the last recovered message, s since the Unix epoch (MCAP), or null.
    pub last_message_wall_s: Option<f64>,
    /// Frames into the firmware.
    pub frames_in: u64,
    /// Frames out of the firmware.
    pub frames_out: u64,
    /// Whether `--verify` ran.
    pub verified: bool,
    /// Ticks re-run.
    pub ticks: u64,
    /// Frames compared.
    pub frames_compared: u64,
    /// Mismatching frames.
    pub mismatches: u64,
    /// The first mismatches.
    pub first_mismatches: Vec<Mismatch>,
    /// Where the firmware configuration came from.
    pub params_source: String,
    /// Whether the re-run ran while the log was read (one pass, the log never held whole: an
    /// MCAP log's `--verify`); false where the log was read whole first.
    pub streamed: bool,
    /// Wall time of the whole command (reading the log included), s.
    pub wall_time_s: f64,
    /// Reading and grouping the log, s: before the re-run, or alongside it where `streamed`.
    pub read_time_s: f64,
    /// Simulated seconds re-run per wall second of the whole command.
    pub throughput: f64,
    /// With `--m4`: the Cortex-M4 build's memory, stack and instructions per tick.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub m4: Option<crate::devices::cortex_m4::M4Report>,
    /// What `--live` served (with `--bus`), or null without it.
    pub live: Option<crate::live::LiveSummary>,
}

/// How a caller runs a replay plan.
#[derive(Debug, Default, Clone, Copy)]
pub struct ReplayOptions {
    /// Draw a progress bar on a terminal's stderr.
    pub progress: bool,
    /// Read the whole log before re-running it, as a re-run on a bus or on the Cortex-M4 build
    /// always does; else the firmware in this process is re-run on an MCAP log while it is
    /// being read (see `stream::verify_streaming`). The tests compare the two.
    pub whole_log: bool,
}

/// Runs a replay plan: reads its log and, where the plan has a re-run, re-runs it and compares;
/// the re-run's log, if the plan has one, is complete when it returns.
pub fn run(plan: &ReplayPlan, options: &ReplayOptions) -> Result<ReplaySummary, HostError> {
    let started = Instant::now();
    let is_mcap = {
        let _read = tracing::info_span!("replay phase", phase = "sniff").entered();
        sniff(&plan.log)?
    };
    if is_mcap && !options.whole_log && plan.rerun == Some(Rerun::InProcess) {
        let _verify = tracing::info_span!("replay phase", phase = "read and verify").entered();
        if let Some(summary) = stream::verify_streaming(plan, options, started)? {
            return Ok(summary);
        }
    }
    let (contents, corner) = {
        let _read = tracing::info_span!("replay phase", phase = "read").entered();
        read_log(plan, is_mcap, plan.rerun.is_some())?
    };
    let (params, params_source) = resolve_params(plan, contents.params.as_ref())?;
    let mut summary = new_summary(plan, &contents, params_source);
    let Some(rerun) = &plan.rerun else {
        return Ok(summary);
    };
    summary.verified = true;
    let mut ticks = contents.ticks;
    if contents.truncated.is_some() {
        ticks.drop_last();
    }
    summary.read_time_s = started.elapsed().as_secs_f64();
    let _verify = tracing::info_span!("replay phase", phase = "verify").entered();
    // Bound before the re-run starts: a busy port is refused input.
    let live = plan.live.map(crate::live::Live::bind).transpose()?;
    let mut log = start_out_log(plan, &params, corner, live.as_ref())?;
    let run = Rerunning {
        plan,
        rerun,
        quiet: !options.progress,
        params: &params,
        corner,
    };
    let verdict = run.ticks(&ticks, &mut summary, &mut log)?;
    verdict.write_into(&mut summary);
    let mut summary = finish(summary, log, started)?;
    summary.live = live.map(crate::live::Live::finish);
    Ok(summary)
}

/// Whether the log is MCAP (by its magic); an empty file, or one named `.mcap` without the
/// magic, is not a log.
fn sniff(path: &Path) -> Result<bool, HostError> {
    use std::io::Read;
    let io = |source| HostError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut head = [0u8; 8];
    let mut f = std::fs::File::open(path).map_err(io)?;
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]).map_err(io)? {
            0 => break,
            k => n += k,
        }
    }
    if n == 0 {
        return Err(bad_log(path, "the file is empty: not a log".into()));
    }
    let is_mcap = head[..n].starts_with(MCAP_MAGIC);
    let named_mcap = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if named_mcap && !is_mcap {
        return Err(bad_log(
            path,
            "named .mcap but it does not start with the MCAP magic: not an MCAP file".into(),
        ));
    }
    Ok(is_mcap)
}

/// The whole log read (its ticks kept when they are to be re-run), and the corner it is for.
fn read_log(
    plan: &ReplayPlan,
    is_mcap: bool,
    keep_ticks: bool,
) -> Result<(LogContents, Corner), HostError> {
    let io = |source| HostError::Io {
        path: plan.log.clone(),
        source,
    };
    if is_mcap {
        let c = read_mcap(&plan.log, keep_ticks).map_err(|e| match e {
            ReadFailure::Io(source) => io(source),
            ReadFailure::Bad(why) => bad_log(&plan.log, why),
        })?;
        let corner = mcap_corner(plan.corner, c.params.as_ref());
        Ok((c, corner))
    } else {
        let (c, corner) = read_candump(&plan.log, plan.corner)?;
        Ok((c, plan.corner.unwrap_or(corner)))
    }
}

/// A re-run of the whole log's ticks, configured.
struct Rerunning<'a> {
    plan: &'a ReplayPlan,
    rerun: &'a Rerun,
    /// No progress bar.
    quiet: bool,
    params: &'a RunParams,
    corner: Corner,
}

impl Rerunning<'_> {
    /// Re-runs the logged ticks on the firmware (in process, on the Cortex-M4 build in qemu, or
    /// on a bus) and compares what it sends with the log, tick by tick.
    fn ticks(
        &self,
        ticks: &Ticks,
        summary: &mut ReplaySummary,
        log: &mut Option<LogSink>,
    ) -> Result<Verdict, HostError> {
        let (params, corner, show) = (self.params, self.corner, self.plan.show);
        let mut progress = Progress::new(ticks.spans.len() as u64, "ticks", self.quiet);
        let mut verdict = Verdict::new(corner);
        let mut state = firmware::protocol::WireState::Boot as u8;
        let mut compare = |verdict: &mut Verdict,
                           t_us: u64,
                           inbound: &[Frame],
                           logged: &[Frame],
                           got: &[Frame]| {
            log_tick(log, corner, &mut state, t_us, inbound, got);
            verdict.tick(show, t_us, logged, got);
            if verdict.ticks & CHECK_MASK == 0 {
                progress.update(verdict.ticks);
            }
        };
        match self.rerun {
            Rerun::M4 { elf } => {
                let cfg = params.firmware_config(corner);
                let (outs, report) = crate::devices::cortex_m4::rerun(
                    elf,
                    &cfg,
                    ticks.iter().map(|(t_us, inbound, _)| (t_us, inbound)),
                )?;
                for ((t_us, inbound, logged), got) in ticks.iter().zip(&outs) {
                    compare(&mut verdict, t_us, inbound, logged, got);
                }
                summary.m4 = Some(report);
            }
            Rerun::InProcess => {
                let mut fw = Firmware::new(params.firmware_config(corner));
                for (t_us, inbound, logged) in ticks.iter() {
                    let got = fw.step(t_us, inbound);
                    compare(&mut verdict, t_us, inbound, logged, &got);
                }
            }
            Rerun::Bus { iface, pacing } => {
                let playback = bus::Playback {
                    iface,
                    pacing: *pacing,
                    log: &self.plan.log,
                    show,
                    quiet: self.quiet,
                };
                playback.rerun(ticks, corner, summary, &mut verdict, &mut compare)?;
            }
        }
        progress.finish();
        Ok(verdict)
    }
}

/// The report's fields that reading the log gives (`verified`: whether it is a re-run's).
fn new_summary(plan: &ReplayPlan, contents: &LogContents, params_source: String) -> ReplaySummary {
    ReplaySummary {
        log: plan.log.display().to_string(),
        format: contents.format.to_string(),
        messages_recovered: contents.messages,
        chunks_skipped: contents.chunks_skipped,
        truncated: contents.truncated.clone(),
        sim_time_s: contents.last_log_time_us as f64 * 1e-6,
        last_message_wall_s: contents.last_publish_ns.map(|n| n as f64 * 1e-9),
        frames_in: contents.frames_in,
        frames_out: contents.frames_out,
        verified: false,
        ticks: 0,
        frames_compared: 0,
        mismatches: 0,
        first_mismatches: Vec::new(),
        params_source,
        streamed: false,
        wall_time_s: 0.0,
        read_time_s: 0.0,
        throughput: 0.0,
        m4: None,
        live: None,
    }
}

/// Writes the report into the replay's own log, then times the whole command.
fn finish(
    mut summary: ReplaySummary,
    log: Option<LogSink>,
    started: Instant,
) -> Result<ReplaySummary, HostError> {
    if let Some(log) = log {
        log.finish_with_summary(&summary)?;
    }
    summary.wall_time_s = started.elapsed().as_secs_f64();
    summary.throughput = if summary.wall_time_s > 0.0 {
        summary.sim_time_s / summary.wall_time_s
    } else {
        f64::INFINITY
    };
    Ok(summary)
}

/// The firmware configuration of a re-run: the plan's parameter file's, else the log's own
/// `/run/params`, else the defaults; with where it came from.
fn resolve_params(
    plan: &ReplayPlan,
    logged: Option<&serde_json::Value>,
) -> Result<(RunParams, String), HostError> {
    match (&plan.params, logged.and_then(|p| p["params_toml"].as_str())) {
        (Some(ParamsFile { path, params }), _) => Ok((*params, path.display().to_string())),
        (None, Some(toml)) => Ok((
            RunParams::from_toml(&plan.log, toml)?,
            "the log's /run/params".to_string(),
        )),
        (None, None) => Ok((
            RunParams::default(),
            "defaults (the log carries no parameters)".to_string(),
        )),
    }
}

/// The corner of an MCAP log: the plan's, else the log's `/run/params`, else corner 0.
fn mcap_corner(arg: Option<Corner>, logged: Option<&serde_json::Value>) -> Corner {
    arg.or_else(|| {
        logged
            .and_then(|p| p["corner"].as_u64())
            .and_then(|c| u8::try_from(c).ok())
            .and_then(Corner::new)
    })
    .unwrap_or_default()
}

/// The re-run's own log (`--log` of a replay): the frames that went into the re-run firmware
/// and what came out.
fn start_out_log(
    plan: &ReplayPlan,
    params: &RunParams,
    corner: Corner,
    live: Option<&crate::live::Live>,
) -> Result<Option<LogSink>, HostError> {
    crate::run_log::RunLog {
        mcap: plan.out_log.clone(),
        candump: None,
        mf4: None,
        iface: plan.bus().unwrap_or("replay"),
        command: "replay",
        params,
        fields: serde_json::json!({
            "source": plan.log.display().to_string(),
            "corner": corner.raw(),
            "bus": plan.bus(),
        }),
        backpressure: Backpressure::Block,
        live,
    }
    .start()
}

/// One re-run tick into the replay's own log: the frames both ways, and each FW_STATUS the
/// firmware sent decoded onto `/firmware/status` (with a change of its state onto
/// `/firmware/state`), as a closed-loop run logs them, so that the re-run's log and its live
/// view show the firmware's state, faults, speed estimate and power, not only frames. `state`
/// is the last state logged (Boot before the first status).
fn log_tick(
    log: &mut Option<LogSink>,
    corner: Corner,
    state: &mut u8,
    t_us: u64,
    inbound: &[Frame],
    got: &[Frame],
) {
    use firmware::protocol::{decode, Message};
    let Some(log) = log else {
        return;
    };
    log.frames_sent(t_us, Dir::HostToFirmware, inbound);
    log.frames_sent(t_us, Dir::FirmwareToHost, got);
    for frame in got {
        let Ok(Message::FwStatus(status)) = decode(frame, corner).map(|d| d.message) else {
            continue;
        };
        log.push(crate::log::Record::Status { t_us, status });
        let to = status.state as u8;
        if to != *state {
            log.push(crate::log::Record::StateChange {
                t_us,
                from: *state,
                to,
                faults: status.faults,
            });
            *state = to;
        }
    }
}

#[cfg(test)]
mod tests;
