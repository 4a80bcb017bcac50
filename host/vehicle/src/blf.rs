//! Vector BLF (binary logging format) logs, as CANalyzer/CANoe and python-can's `BLFWriter`
//! write them.
//!
//! A file is a `LOGG` header (its size in its second field; the measurement's start as a
//! Windows `SYSTEMTIME` at byte 40), then `LOBJ` objects, each padded to four bytes. Log
//! containers (object type 10) hold further objects, stored or zlib-compressed; an object may
//! continue from one container into the next. Objects inside a container may be followed by up to
//! four bytes of padding, so the next `LOBJ` is searched for in the next eight bytes, as Vector's
//! and python-can's readers do. Each object has a version 1 or 2 header whose flags say whether
//! its timestamp counts 10 µs or 1 ns from the start.
//!
//! Read: `CAN_MESSAGE` (1), `CAN_MESSAGE2` (86), `CAN_FD_MESSAGE` (100), `CAN_FD_MESSAGE_64` (101)
//! as data frames; remote frames and every other object type (error frames, statistics, other
//! buses) are skipped by their declared size. Every size is checked before it is used: an object
//! larger than [`MAX_OBJECT_BYTES`], a container that inflates past [`MAX_CONTAINER_BYTES`], a
//! field past the end of its object, or a file that ends inside an object is an error naming the
//! byte.

use crate::{BusFrame, LogError};
use std::io::Read;
use std::path::Path;

/// The largest object read (python-can writes containers of 128 KiB; Vector's are smaller).
pub const MAX_OBJECT_BYTES: usize = 4 << 20;
/// The most a container may inflate to.
pub const MAX_CONTAINER_BYTES: usize = 16 << 20;

const OBJ_HEADER_BASE: usize = 16;
const LOG_CONTAINER: u32 = 10;
const CAN_MESSAGE: u32 = 1;
const CAN_MESSAGE2: u32 = 86;
const CAN_FD_MESSAGE: u32 = 100;
const CAN_FD_MESSAGE_64: u32 = 101;
const TIME_TEN_MICS: u32 = 1;
const CAN_MSG_EXT: u32 = 0x8000_0000;

/// `n` bytes at `at` of `b`, or what is missing.
fn field(b: &[u8], at: usize, n: usize) -> Result<&[u8], String> {
    b.get(at..at.saturating_add(n)).ok_or_else(|| {
        format!(
            "a field of {n} bytes at {at} is past the object's {} bytes",
            b.len()
        )
    })
}

fn u16_at(b: &[u8], at: usize) -> Result<u16, String> {
    let f = field(b, at, 2)?;
    Ok(u16::from_le_bytes([f[0], f[1]]))
}

fn u32_at(b: &[u8], at: usize) -> Result<u32, String> {
    let f = field(b, at, 4)?;
    Ok(u32::from_le_bytes([f[0], f[1], f[2], f[3]]))
}

fn u64_at(b: &[u8], at: usize) -> Result<u64, String> {
    let lo = u32_at(b, at)?;
    let hi = u32_at(b, at + 4)?;
    Ok(u64::from(hi) << 32 | u64::from(lo))
}

/// Days from 1970-01-01 to a proleptic Gregorian date (Howard Hinnant's `days_from_civil`).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// A `SYSTEMTIME` (year, month, weekday, day, hour, minute, second, ms) as ns since the Unix
/// epoch; 0 where it is not a date from 1970 on (python-can leaves it zero when unset) or lies
/// past what ns since 1970 hold in 63 bits (the year 2262).
fn systemtime_ns(b: &[u8]) -> u64 {
    let w: Vec<i64> = (0..8)
        .map(|i| u16_at(b, 2 * i).map_or(0, i64::from))
        .collect();
    let (y, mo, d, h, mi, s, ms) = (w[0], w[1], w[3], w[4], w[5], w[6], w[7]);
    if !(1970..=9999).contains(&y) || !(1..=12).contains(&mo) || !(1..=31).contains(&d) {
        return 0;
    }
    if h > 23 || mi > 59 || s > 60 || ms > 999 {
        return 0;
    }
    let secs = days_from_civil(y, mo, d) * 86_400 + h * 3600 + mi * 60 + s;
    secs.checked_mul(1_000_000_000)
        .and_then(|ns| ns.checked_add(ms * 1_000_000))
        .and_then(|ns| u64::try_from(ns).ok())
        .unwrap_or(0)
}

/// One object's frame (`None`: not a data frame, or a type not read). `obj` is the whole
/// object, header included.
fn frame_of(obj: &[u8], start_ns: u64) -> Result<Option<BusFrame>, String> {
    let header_size = usize::from(u16_at(obj, 4)?);
    let version = u16_at(obj, 6)?;
    let obj_type = u32_at(obj, 12)?;
    if !matches!(
        obj_type,
        CAN_MESSAGE | CAN_MESSAGE2 | CAN_FD_MESSAGE | CAN_FD_MESSAGE_64
    ) {
        return Ok(None);
    }
    if !(1..=2).contains(&version) || header_size < 32 || header_size > obj.len() {
        return Err(format!(
            "object header version {version} of {header_size} bytes in an object of {}",
            obj.len()
        ));
    }
    let flags = u32_at(obj, 16)?;
    let ticks = u64_at(obj, 24)?;
    let since_start = if flags == TIME_TEN_MICS {
        ticks.saturating_mul(10_000)
    } else {
        ticks
    };
    let body = &obj[header_size..];
    let (channel, id, remote, fd, data): (u16, u32, bool, bool, &[u8]) = match obj_type {
        CAN_MESSAGE | CAN_MESSAGE2 => {
            let len = usize::from(field(body, 3, 1)?[0]).min(8);
            let f = field(body, 2, 1)?[0];
            (
                u16_at(body, 0)?,
                u32_at(body, 4)?,
                f & 0x80 != 0,
                false,
                field(body, 8, len)?,
            )
        }
        CAN_FD_MESSAGE => {
            let f = field(body, 2, 1)?[0];
            let fd_flags = field(body, 13, 1)?[0];
            let len = usize::from(field(body, 14, 1)?[0]).min(64);
            let data = field(body, 20, len)?;
            (
                u16_at(body, 0)?,
                u32_at(body, 4)?,
                f & 0x80 != 0,
                fd_flags & 1 != 0,
                data,
            )
        }
        _ => {
            let channel = u16::from(field(body, 0, 1)?[0]);
            let len = usize::from(field(body, 2, 1)?[0]).min(64);
            let fd_flags = u32_at(body, 12)?;
            let data = field(body, 40, len)?;
            let (remote, fd) = (fd_flags & 0x0010 != 0, fd_flags & 0x1000 != 0);
            (channel, u32_at(body, 4)?, remote, fd, data)
        }
    };
    if remote {
        return Ok(None);
    }
    let extended = id & CAN_MSG_EXT != 0;
    let raw = id & !CAN_MSG_EXT;
    if raw > if extended { 0x1FFF_FFFF } else { 0x7FF } {
        return Err(format!("identifier 0x{raw:X} is out of range"));
    }
    crate::frame_length(data.len())?;
    let mut frame = BusFrame::new(start_ns.saturating_add(since_start), raw, extended, data);
    frame.fd = fd || data.len() > 8;
    frame.channel = channel;
    Ok(Some(frame))
}

/// The reader's state between objects.
struct Reader<'a, R> {
    path: &'a Path,
    src: R,
    /// Bytes of the file read so far.
    offset: u64,
    start_ns: u64,
    /// The start of an object that continues in the next container.
    tail: Vec<u8>,
}

impl<R: Read> Reader<'_, R> {
    fn error(&self, offset: u64, what: String) -> LogError {
        LogError::Binary {
            path: self.path.to_path_buf(),
            offset,
            what,
        }
    }

    /// Fills `buf`, or says how much the file lacks.
    fn read_exact(&mut self, buf: &mut [u8], what: &str) -> Result<usize, LogError> {
        let n = crate::read_up_to(&mut self.src, buf).map_err(|source| LogError::Io {
            path: self.path.to_path_buf(),
            source,
        })?;
        self.offset += n as u64;
        if n > 0 && n < buf.len() {
            return Err(self.error(
                self.offset,
                format!("the file ends inside {what} ({n} of {} bytes)", buf.len()),
            ));
        }
        Ok(n)
    }

    fn file_header(&mut self) -> Result<(), LogError> {
        let mut head = [0u8; 72];
        if self.read_exact(&mut head, "the file header")? == 0 || &head[..4] != b"LOGG" {
            return Err(self.error(0, "no `LOGG` file header: not a BLF file".into()));
        }
        let size = u32_at(&head, 4).map_err(|w| self.error(4, w))? as usize;
        if !(72..=4096).contains(&size) {
            return Err(self.error(4, format!("a file header of {size} bytes")));
        }
        self.start_ns = systemtime_ns(&head[40..56]);
        let mut rest = vec![0u8; size - 72];
        self.read_exact(&mut rest, "the file header")?;
        Ok(())
    }

    /// The objects inside container data (the previous container's tail first).
    fn container(
        &mut self,
        at: u64,
        data: &[u8],
        each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
    ) -> Result<u64, LogError> {
        let mut buf = std::mem::take(&mut self.tail);
        buf.extend_from_slice(data);
        let mut pos = 0;
        let mut frames = 0;
        while pos < buf.len() {
            let window = &buf[pos..buf.len().min(pos + 8)];
            let Some(skip) = window.windows(4).position(|w| w == b"LOBJ") else {
                if buf.len() - pos < 8 {
                    break;
                }
                return Err(self.error(at, format!("no object at byte {pos} of a container")));
            };
            pos += skip;
            if buf.len() - pos < OBJ_HEADER_BASE {
                break;
            }
            let size = u32_at(&buf, pos + 8).map_err(|w| self.error(at, w))? as usize;
            if !(OBJ_HEADER_BASE..=MAX_OBJECT_BYTES).contains(&size) {
                return Err(self.error(at, format!("an object of {size} bytes in a container")));
            }
            if pos + size > buf.len() {
                break;
            }
            let frame = frame_of(&buf[pos..pos + size], self.start_ns)
                .map_err(|w| self.error(at, format!("in a container: {w}")))?;
            if let Some(f) = frame {
                frames += 1;
                each(&f)?;
            }
            pos += size;
        }
        buf.drain(..pos.min(buf.len()));
        if buf.len() > MAX_OBJECT_BYTES {
            return Err(self.error(
                at,
                "an object spans containers past the object limit".into(),
            ));
        }
        self.tail = buf;
        Ok(frames)
    }

    /// A log container's payload, inflated.
    fn inflate(&self, at: u64, body: &[u8]) -> Result<Vec<u8>, LogError> {
        let method = u16_at(body, 0).map_err(|w| self.error(at, w))?;
        let size = u32_at(body, 8).map_err(|w| self.error(at, w))? as usize;
        let data = &body[16.min(body.len())..];
        if size > MAX_CONTAINER_BYTES {
            return Err(self.error(at, format!("a container of {size} bytes inflated")));
        }
        match method {
            0 => Ok(data.to_vec()),
            2 => miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(data, MAX_CONTAINER_BYTES)
                .map_err(|e| self.error(at, format!("a container does not inflate: {e}"))),
            m => Err(self.error(
                at,
                format!("container compression method {m} (0 or 2 known)"),
            )),
        }
    }

    fn run(
        &mut self,
        each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
    ) -> Result<u64, LogError> {
        self.file_header()?;
        let mut frames = 0;
        loop {
            let at = self.offset;
            let mut base = [0u8; OBJ_HEADER_BASE];
            if self.read_exact(&mut base, "an object header")? == 0 {
                break;
            }
            if &base[..4] != b"LOBJ" {
                return Err(self.error(at, "no `LOBJ` object signature".into()));
            }
            let size = u32_at(&base, 8).map_err(|w| self.error(at, w))? as usize;
            if !(OBJ_HEADER_BASE + 16..=MAX_OBJECT_BYTES).contains(&size) {
                return Err(self.error(at, format!("an object of {size} bytes")));
            }
            let mut obj = vec![0u8; size];
            obj[..OBJ_HEADER_BASE].copy_from_slice(&base);
            self.read_exact(&mut obj[OBJ_HEADER_BASE..], "an object")?;
            // Padding to four bytes; the file may end in it.
            let mut pad = [0u8; 3];
            let n = crate::read_up_to(&mut self.src, &mut pad[..size % 4]).unwrap_or(0);
            self.offset += n as u64;
            if u32_at(&base, 12).map_err(|w| self.error(at, w))? == LOG_CONTAINER {
                let data = self.inflate(at, &obj[OBJ_HEADER_BASE..])?;
                frames += self.container(at, &data, each)?;
            } else if let Some(f) = frame_of(&obj, self.start_ns).map_err(|w| self.error(at, w))? {
                frames += 1;
                each(&f)?;
            }
        }
        if self.tail.len() >= OBJ_HEADER_BASE {
            return Err(self.error(
                self.offset,
                "the file ends inside an object of the last container (truncated)".into(),
            ));
        }
        Ok(frames)
    }
}

/// Streams the frames of a BLF log to `each`; the number of frames.
pub fn for_each(
    path: &Path,
    src: impl Read,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
) -> Result<u64, LogError> {
    Reader {
        path,
        src,
        offset: 0,
        start_ns: 0,
        tail: Vec::new(),
    }
    .run(each)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn systemtime_is_the_unix_time() {
        // 2026-12-22 10:50:27.125 UTC = 1 797 936 627.125 s (date -d @1797936627).
        let st: Vec<u8> = [2026u16, 12, 2, 22, 10, 50, 27, 125]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(systemtime_ns(&st), 1_797_936_627_125_000_000);
        assert_eq!(systemtime_ns(&[0; 16]), 0);
        // 9999-12-31: a valid SYSTEMTIME past 2262 (the fuzz target found it overflowing).
        let mut late = [0u8; 16];
        for (i, v) in [9999u16, 12, 0, 31, 23, 59, 59, 999].iter().enumerate() {
            late[2 * i..2 * i + 2].copy_from_slice(&v.to_le_bytes());
        }
        assert_eq!(systemtime_ns(&late), 0);
    }

    #[test]
    fn hostile_sizes_are_errors() {
        let read = |bytes: &[u8]| for_each(Path::new("t.blf"), bytes, &mut |_| Ok(()));
        assert!(read(b"").is_err());
        assert!(read(b"LOGG")
            .expect_err("refused")
            .to_string()
            .contains("ends inside"));
        let mut head = vec![0u8; 144];
        head[..4].copy_from_slice(b"LOGG");
        head[4..8].copy_from_slice(&144u32.to_le_bytes());
        assert_eq!(read(&head).expect("an empty log"), 0);
        let mut huge = head.clone();
        huge.extend_from_slice(b"LOBJ\x20\x00\x01\x00");
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        huge.extend_from_slice(&10u32.to_le_bytes());
        let e = read(&huge).expect_err("refused").to_string();
        assert!(e.contains("byte 144") && e.contains("an object of"), "{e}");
        let mut cut = head.clone();
        cut.extend_from_slice(b"LOBJ\x20\x00\x01\x00");
        cut.extend_from_slice(&64u32.to_le_bytes());
        cut.extend_from_slice(&1u32.to_le_bytes());
        cut.extend_from_slice(&[0; 10]);
        assert!(read(&cut)
            .expect_err("refused")
            .to_string()
            .contains("ends inside an object"));
    }

    #[test]
    fn a_data_length_no_bus_carries_is_an_error() {
        // One CAN_FD_MESSAGE object (32-byte header, version 1) with 13 valid data bytes.
        let mut obj = Vec::new();
        obj.extend_from_slice(b"LOBJ");
        obj.extend_from_slice(&32u16.to_le_bytes());
        obj.extend_from_slice(&1u16.to_le_bytes());
        obj.extend_from_slice(&116u32.to_le_bytes());
        obj.extend_from_slice(&CAN_FD_MESSAGE.to_le_bytes());
        obj.extend_from_slice(&[0; 16]);
        let mut body = [0u8; 84];
        body[4..8].copy_from_slice(&0x123u32.to_le_bytes());
        body[13] = 1;
        body[14] = 13;
        obj.extend_from_slice(&body);
        let e = frame_of(&obj, 0).expect_err("refused");
        assert!(e.contains("13 bytes is not a CAN FD length"), "{e}");
        body[14] = 12;
        obj.truncate(32);
        obj.extend_from_slice(&body);
        let f = frame_of(&obj, 0).expect("reads").expect("a frame");
        assert_eq!((f.id, f.fd, f.len), (0x123, true, 12));
    }
}
