//! `recd convert IN OUT`: the frames of a CAN log written in another format, for a colleague's
//! tool (docs/vehicle-logs.md). In: candump, Vector ASC or BLF (`recd_vehicle`), or a `recd`
//! MCAP log (both directions' frames, at their log times). Out, by the name: `.log` (candump),
//! `.asc`, `.mf4` (ASAM MDF 4.10: the frames as CAN bus logging, and from an MCAP log the
//! plant's signals as a channel group with units, `recd_vehicle::mf4`), or `.mcap` (a vehicle
//! log's frames on `/can/bus`, `recd_log::bus`; a `recd` MCAP log is one already). The output is
//! streamed to a temporary file in its folder and renamed over the target when every frame is
//! written, so a failed conversion leaves no half file; memory stays
//! at one line whatever the input's size.

use crate::error::HostError;
use crate::spec::ConvertSpec;
use recd_log::bus::BusMcap;
use recd_vehicle::mf4::{FloatChannel, Mf4Writer};
use recd_vehicle::write::{asc_line, candump_line, TextFormat, ASC_FOOTER};
use recd_vehicle::BusFrame;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// What a conversion did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConvertReport {
    /// The input.
    pub input: String,
    /// The input's format.
    pub input_format: &'static str,
    /// The output.
    pub output: String,
    /// The output's format.
    pub output_format: &'static str,
    /// Frames written.
    pub frames: u64,
}

impl super::Report for ConvertReport {
    fn to_text(&self) -> String {
        format!(
            "converted {} frames: {} ({}) -> {} ({})\n",
            self.frames, self.input, self.input_format, self.output, self.output_format
        )
    }
}

/// `recd convert`.
pub fn command(spec: &ConvertSpec, json: bool) -> Result<crate::render::Output, HostError> {
    Ok(super::output(&run(spec)?, json, None))
}

/// The output formats, by the output's name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutFormat {
    Text(TextFormat),
    Mf4,
    Mcap,
}

/// The output format by the output's name.
fn output_format(path: &Path) -> Result<OutFormat, HostError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("log") => Ok(OutFormat::Text(TextFormat::Candump)),
        Some("asc") => Ok(OutFormat::Text(TextFormat::Asc)),
        Some("mf4") => Ok(OutFormat::Mf4),
        Some("mcap") => Ok(OutFormat::Mcap),
        _ => Err(crate::spec::SpecError::new(
            "OUT",
            format!(
                "`{}`: recd writes candump (`.log`), ASC (`.asc`), MF4 (`.mf4`) or MCAP (`.mcap`)",
                path.display()
            ),
        )
        .into()),
    }
}

/// One item of a log handed to the output.
enum Item<'a> {
    /// A frame, and whether the logging node sent it.
    Frame(&'a BusFrame, bool),
    /// A plant state at a time, ns (MCAP logs only).
    Plant(u64, [f32; 26]),
}

type Each<'a> = dyn FnMut(Item<'_>) -> Result<(), recd_vehicle::LogError> + 'a;

fn is_mcap(input: &Path) -> bool {
    input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

/// Streams the frames (and an MCAP log's plant states) of `input` to `each`; its format.
fn read_items(input: &Path, each: &mut Each<'_>) -> Result<&'static str, HostError> {
    if !is_mcap(input) {
        let format = recd_vehicle::Format::detect(input)?;
        recd_vehicle::for_each_frame(input, &mut |f| each(Item::Frame(f, false)))?;
        return Ok(match format {
            recd_vehicle::Format::Candump => "candump",
            recd_vehicle::Format::Asc => "asc",
            recd_vehicle::Format::Blf => "blf",
            recd_vehicle::Format::Mf4 => "mf4",
        });
    }
    let file = std::fs::File::open(input).map_err(|source| HostError::Io {
        path: input.to_path_buf(),
        source,
    })?;
    let mut failed = None;
    recd_log::messages::for_each(std::io::BufReader::new(file), |m| {
        if failed.is_some() {
            return;
        }
        use recd_log::messages::Message;
        failed = match m {
            Message::Frame { t_us, dir, frame } => {
                let data = &frame.data[..usize::from(frame.len)];
                let f = BusFrame::new(t_us * 1000, u32::from(frame.id.raw()), false, data);
                each(Item::Frame(&f, dir == recd_log::Dir::HostToFirmware)).err()
            }
            Message::Bus(f) => each(Item::Frame(&f, false)).err(),
            Message::Plant { t_us, state } => each(Item::Plant(t_us * 1000, state.values())).err(),
            _ => None,
        };
    })
    .map_err(|e| HostError::BadValue {
        option: "IN",
        why: format!("{}: {e}", input.display()),
    })?;
    match failed {
        Some(e) => Err(e.into()),
        None => Ok("mcap"),
    }
}

/// Where the items go.
enum Sink {
    Text {
        format: TextFormat,
        w: std::io::BufWriter<tempfile::NamedTempFile>,
        line: String,
        start_ns: Option<u64>,
    },
    /// Made at the first item (its time is the file's start, from an MCAP log zero).
    Mf4(Option<Mf4Writer>),
    /// Boxed: the writer holds its chunk buffers' headers and the zstd state inline.
    Mcap(Box<BusMcap<std::io::BufWriter<tempfile::NamedTempFile>>>),
}

impl Sink {
    fn put(&mut self, item: Item<'_>, spec: &ConvertSpec, mcap: bool) -> std::io::Result<()> {
        match self {
            Sink::Text {
                format,
                w,
                line,
                start_ns,
            } => {
                let Item::Frame(f, _) = item else {
                    return Ok(());
                };
                line.clear();
                match format {
                    TextFormat::Candump => candump_line(line, f, &spec.iface),
                    TextFormat::Asc => {
                        let start = *start_ns.get_or_insert_with(|| {
                            line.push_str(&recd_vehicle::write::asc_header(f.time_ns));
                            f.time_ns
                        });
                        asc_line(line, f, start);
                    }
                }
                w.write_all(line.as_bytes())
            }
            Sink::Mf4(writer) => {
                let w = match writer {
                    Some(w) => w,
                    None => {
                        let (start, plant) = match (&item, mcap) {
                            (_, true) => (0, Some(plant_channels())),
                            (Item::Frame(f, _), false) => (f.time_ns, None),
                            (Item::Plant(t, _), false) => (*t, None),
                        };
                        writer.insert(Mf4Writer::create(&spec.output, start, !mcap, plant)?)
                    }
                };
                match item {
                    Item::Frame(f, tx) => w.frame(f, tx),
                    Item::Plant(t, v) => w.plant(t, &v),
                }
            }
            Sink::Mcap(w) => match item {
                Item::Frame(f, _) => w.frame(f).map_err(std::io::Error::other),
                Item::Plant(..) => Ok(()),
            },
        }
    }
}

/// The MF4 plant group's channels.
pub fn plant_channels() -> Vec<FloatChannel> {
    recd_log::topics::ros1::PLANT_CHANNELS
        .iter()
        .map(|(name, unit)| FloatChannel {
            name: (*name).to_string(),
            unit: (*unit).to_string(),
        })
        .collect()
}

/// Converts `spec.input` into `spec.output`.
pub fn run(spec: &ConvertSpec) -> Result<ConvertReport, HostError> {
    let format = output_format(&spec.output)?;
    let name_ok = |c: char| c.is_ascii_alphanumeric() || "_.-".contains(c);
    if spec.iface.is_empty() || spec.iface.len() > 15 || !spec.iface.chars().all(name_ok) {
        return Err(crate::spec::SpecError::new(
            "iface",
            format!(
                "`{}` is not an interface name (1–15 of A–Z, a–z, 0–9, `_.-`)",
                spec.iface
            ),
        )
        .into());
    }
    let out = &spec.output;
    let io = |source| HostError::Io {
        path: out.clone(),
        source,
    };
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mcap = is_mcap(&spec.input);
    if mcap && format == OutFormat::Mcap {
        return Err(crate::spec::SpecError::new(
            "OUT",
            format!(
                "`{}` is an MCAP log already: copy it, or convert it to `.log`, `.asc` or `.mf4`",
                spec.input.display()
            ),
        )
        .into());
    }
    let scratch = || {
        let tmp = tempfile::Builder::new()
            .prefix(".recd-")
            .suffix(".tmp")
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .tempfile_in(dir)
            .map_err(io)?;
        Ok::<_, HostError>(std::io::BufWriter::with_capacity(1 << 16, tmp))
    };
    let mut sink = match format {
        OutFormat::Text(format) => Sink::Text {
            format,
            w: scratch()?,
            line: String::with_capacity(512),
            start_ns: None,
        },
        OutFormat::Mf4 => Sink::Mf4(None),
        OutFormat::Mcap => Sink::Mcap(Box::new(
            BusMcap::new(scratch()?).map_err(|e| io(std::io::Error::other(e)))?,
        )),
    };
    let mut frames = 0u64;
    let input_format = read_items(&spec.input, &mut |item| {
        frames += u64::from(matches!(item, Item::Frame(..)));
        sink.put(item, spec, mcap)
            .map_err(|source| recd_vehicle::LogError::Io {
                path: out.clone(),
                source,
            })
    })?;
    finish(sink, spec).map_err(io)?;
    crate::files::sync_dir(dir)?;
    Ok(ConvertReport {
        input: spec.input.display().to_string(),
        input_format,
        output: out.display().to_string(),
        output_format: match format {
            OutFormat::Text(TextFormat::Candump) => "candump",
            OutFormat::Text(TextFormat::Asc) => "asc",
            OutFormat::Mf4 => "mf4",
            OutFormat::Mcap => "mcap",
        },
        frames,
    })
}

/// Completes the output and renames it over `spec.output`.
fn finish(sink: Sink, spec: &ConvertSpec) -> std::io::Result<()> {
    match sink {
        Sink::Text {
            format,
            mut w,
            start_ns,
            ..
        } => {
            if format == TextFormat::Asc {
                if start_ns.is_none() {
                    w.write_all(recd_vehicle::write::asc_header(0).as_bytes())?;
                }
                w.write_all(ASC_FOOTER.as_bytes())?;
            }
            persist(w, spec)
        }
        Sink::Mf4(writer) => {
            let w = match writer {
                Some(w) => w,
                None => Mf4Writer::create(&spec.output, 0, false, None)?,
            };
            w.finish().map(drop)
        }
        Sink::Mcap(w) => persist((*w).finish().map_err(std::io::Error::other)?, spec),
    }
}

/// Syncs the scratch file and renames it over `spec.output`.
fn persist(
    w: std::io::BufWriter<tempfile::NamedTempFile>,
    spec: &ConvertSpec,
) -> std::io::Result<()> {
    let tmp = w.into_inner().map_err(|e| e.into_error())?;
    tmp.as_file().sync_all()?;
    tmp.persist(&spec.output).map_err(|e| e.error)?;
    Ok(())
}
