//! `recd convert IN OUT`: the frames of a CAN log written in another format, for a colleague's
//! tool (docs/vehicle-logs.md). In: candump, Vector ASC or BLF (`recd_vehicle`), or a `recd`
//! MCAP log (both directions' frames, at their log times). Out, by the name: `.log` (candump)
//! or `.asc`. The output is streamed to a temporary file in its folder and renamed over the
//! target when every frame is written, so a failed conversion leaves no half file; memory stays
//! at one line whatever the input's size.

use crate::error::HostError;
use crate::spec::ConvertSpec;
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

/// The output format by the output's name.
fn output_format(path: &Path) -> Result<TextFormat, HostError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("log") => Ok(TextFormat::Candump),
        Some("asc") => Ok(TextFormat::Asc),
        _ => Err(crate::spec::SpecError::new(
            "OUT",
            format!(
                "`{}`: recd writes candump (`.log`) or ASC (`.asc`)",
                path.display()
            ),
        )
        .into()),
    }
}

/// Streams the frames of `input` to `each` (MCAP through `recd_log`, the rest through
/// `recd_vehicle`); its format's name.
fn read_frames(
    input: &Path,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), recd_vehicle::LogError>,
) -> Result<&'static str, HostError> {
    let is_mcap = input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if !is_mcap {
        let format = recd_vehicle::Format::detect(input)?;
        recd_vehicle::for_each_frame(input, each)?;
        return Ok(match format {
            recd_vehicle::Format::Candump => "candump",
            recd_vehicle::Format::Asc => "asc",
            recd_vehicle::Format::Blf => "blf",
        });
    }
    let file = std::fs::File::open(input).map_err(|source| HostError::Io {
        path: input.to_path_buf(),
        source,
    })?;
    let mut failed = None;
    recd_log::messages::for_each(std::io::BufReader::new(file), |m| {
        if let recd_log::messages::Message::Frame { t_us, frame, .. } = m {
            if failed.is_none() {
                let f = BusFrame::new(
                    t_us * 1000,
                    u32::from(frame.id.raw()),
                    false,
                    &frame.data[..usize::from(frame.len)],
                );
                failed = each(&f).err();
            }
        }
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
    let tmp = tempfile::Builder::new()
        .prefix(".recd-")
        .suffix(".tmp")
        .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
        .tempfile_in(dir)
        .map_err(io)?;
    let mut w = std::io::BufWriter::with_capacity(1 << 16, tmp);
    let mut line = String::with_capacity(512);
    let mut start_ns = None;
    let mut frames = 0u64;
    let input_format = read_frames(&spec.input, &mut |f| {
        line.clear();
        match format {
            TextFormat::Candump => candump_line(&mut line, f, &spec.iface),
            TextFormat::Asc => {
                let start = *start_ns.get_or_insert_with(|| {
                    line.push_str(&recd_vehicle::write::asc_header(f.time_ns));
                    f.time_ns
                });
                asc_line(&mut line, f, start);
            }
        }
        frames += 1;
        w.write_all(line.as_bytes())
            .map_err(|source| recd_vehicle::LogError::Io {
                path: out.clone(),
                source,
            })
    })?;
    if format == TextFormat::Asc {
        if start_ns.is_none() {
            w.write_all(recd_vehicle::write::asc_header(0).as_bytes())
                .map_err(io)?;
        }
        w.write_all(ASC_FOOTER.as_bytes()).map_err(io)?;
    }
    let tmp = w.into_inner().map_err(|e| io(e.into_error()))?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(out).map_err(|e| io(e.error))?;
    crate::files::sync_dir(dir)?;
    Ok(ConvertReport {
        input: spec.input.display().to_string(),
        input_format,
        output: out.display().to_string(),
        output_format: match format {
            TextFormat::Candump => "candump",
            TextFormat::Asc => "asc",
        },
        frames,
    })
}
