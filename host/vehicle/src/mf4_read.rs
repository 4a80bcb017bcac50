//! ASAM MDF 4 logs read for their CAN bus logging: the `CAN_DataFrame` channel groups of a
//! logger's (or asammdf's, or `recd`'s) MF4 file as frames.
//!
//! Read: the identification block (`MDF     4.xx`, finalised or not), the header's start time
//! and data groups; in each, the channel groups with a `CAN_DataFrame` composition (its children
//! found by the last part of their names: `ID`, `IDE`, `DLC`, `DataLength`, `DataBytes`,
//! `BusChannel`) and their master time channel (float, or an integer with a linear conversion);
//! the data as one `DT`, a `DL` list (or `HL` over it) of `DT` and `DZ` blocks (deflate, or
//! transposed then deflated), sorted (one channel group) or unsorted (record ids of 1, 2, 4 or 8
//! bytes, variable-length records of VLSD groups skipped); `DataBytes` fixed in the record or
//! variable-length in an `SD` stream. Every other group (error frames, other buses, signals) is
//! skipped by its record size.
//!
//! Bounds: a block's links and fields are read only inside its declared length; a data block is
//! streamed in pieces of at most 1 MiB; a `DZ` block is at most [`MAX_ZIPPED_BYTES`] and inflates
//! to at most that; an `SD` stream is held whole up to [`MAX_SD_BYTES`]; at most
//! [`MAX_BLOCKS`] blocks are read, a block has at most [`MAX_LINKS`] links, and a chain of
//! blocks that loops back is an error. An unfinalised file (`UnFinMF `) is read as far as its
//! blocks say (a logger that stopped may leave its last data block's length short). Frames come in
//! file order of their data group; the caller orders by time.

use crate::{fd_length, BusFrame, LogError};
use std::collections::HashSet;

/// The blocks of one chain of `next` links, so that a loop is an error rather than endless.
#[derive(Default)]
struct Chain(HashSet<u64>);

impl Chain {
    fn visit(&mut self, r: &Reader<'_>, at: u64) -> Result<(), LogError> {
        if self.0.insert(at) {
            Ok(())
        } else {
            Err(r.err(at, "a chain of blocks that loops back"))
        }
    }
}
use std::os::unix::fs::FileExt;
use std::path::Path;

/// The largest `DZ` block read, and the most it may inflate to.
pub const MAX_ZIPPED_BYTES: u64 = 64 << 20;
/// The largest variable-length signal data (`SD`) stream held.
pub const MAX_SD_BYTES: u64 = 256 << 20;
/// The most blocks followed.
pub const MAX_BLOCKS: usize = 1 << 20;
/// The most links a block may have (a data list's blocks included).
pub const MAX_LINKS: u64 = 1 << 20;

/// A CAN bus-logging group's layout: byte offset, bit offset and bits of each field.
#[derive(Debug, Clone, Default)]
struct Field {
    byte: usize,
    bit: u32,
    bits: u32,
    /// cn_type 1: the record holds an offset into the `SD` stream at this address.
    vlsd: Option<u64>,
    /// Data type (0 unsigned LE, 4 float LE, 10 byte array, …).
    data_type: u8,
    /// A linear conversion: (offset, factor).
    linear: Option<(f64, f64)>,
}

#[derive(Debug, Clone, Default)]
struct CanGroup {
    time: Option<Field>,
    id: Option<Field>,
    ide: Option<Field>,
    dlc: Option<Field>,
    len: Option<Field>,
    data: Option<Field>,
    channel: Option<Field>,
    sd: Vec<u8>,
}

struct Reader<'a> {
    path: &'a Path,
    file: std::fs::File,
    size: u64,
    /// Blocks read so far.
    blocks: usize,
}

/// A block: its id, links and data section.
struct Block {
    id: [u8; 4],
    links: Vec<u64>,
    data: Vec<u8>,
}

fn le(b: &[u8], at: usize, n: usize) -> u64 {
    let mut v = 0u64;
    for (i, byte) in b.iter().skip(at).take(n.min(8)).enumerate() {
        v |= u64::from(*byte) << (8 * i);
    }
    v
}

impl Reader<'_> {
    fn err(&self, offset: u64, what: impl Into<String>) -> LogError {
        LogError::Binary {
            path: self.path.to_path_buf(),
            offset,
            what: what.into(),
        }
    }

    fn read_at(&self, at: u64, buf: &mut [u8]) -> Result<(), LogError> {
        if at.saturating_add(buf.len() as u64) > self.size {
            return Err(self.err(at, format!("{} bytes past the end of the file", buf.len())));
        }
        self.file
            .read_exact_at(buf, at)
            .map_err(|source| LogError::Io {
                path: self.path.to_path_buf(),
                source,
            })
    }

    /// The block at `at`, its data section read only if `max_data` allows it (else empty).
    fn block(&mut self, at: u64, max_data: u64) -> Result<Block, LogError> {
        if at < 64 || !at.is_multiple_of(8) {
            return Err(self.err(at, "a link to no block"));
        }
        self.blocks += 1;
        if self.blocks > MAX_BLOCKS {
            return Err(self.err(at, format!("more than {MAX_BLOCKS} blocks")));
        }
        let mut head = [0u8; 24];
        self.read_at(at, &mut head)?;
        if &head[..2] != b"##" {
            return Err(self.err(at, "no `##` block header"));
        }
        let len = le(&head, 8, 8);
        let links = le(&head, 16, 8);
        if len < 24
            || links > (len - 24) / 8
            || links > MAX_LINKS
            || at.saturating_add(len) > self.size
        {
            return Err(self.err(at, format!("a block of {len} bytes with {links} links")));
        }
        let mut raw = vec![0u8; 8 * links as usize];
        self.read_at(at + 24, &mut raw)?;
        let data_len = len - 24 - 8 * links;
        let mut data = vec![0u8; data_len.min(max_data) as usize];
        self.read_at(at + 24 + 8 * links, &mut data)?;
        Ok(Block {
            id: [head[0], head[1], head[2], head[3]],
            links: (0..links as usize).map(|i| le(&raw, 8 * i, 8)).collect(),
            data,
        })
    }

    fn text(&mut self, at: u64) -> Result<String, LogError> {
        if at == 0 {
            return Ok(String::new());
        }
        let b = self.block(at, 4096)?;
        let end = b.data.iter().position(|&c| c == 0).unwrap_or(b.data.len());
        Ok(String::from_utf8_lossy(&b.data[..end]).into_owned())
    }

    /// A linear conversion (`CC` type 1), or none.
    fn linear(&mut self, at: u64) -> Result<Option<(f64, f64)>, LogError> {
        if at == 0 {
            return Ok(None);
        }
        let b = self.block(at, 256)?;
        let cc_type = b.data.first().copied().unwrap_or(0);
        match cc_type {
            0 => Ok(None),
            1 if b.data.len() >= 40 => {
                let p = |k: usize| f64::from_bits(le(&b.data, 24 + 8 * k, 8));
                Ok(Some((p(0), p(1))))
            }
            t => Err(self.err(
                at,
                format!("a master time conversion of type {t} (0 or 1 read)"),
            )),
        }
    }

    fn field(&mut self, cn: &Block, at: u64) -> Result<Field, LogError> {
        let d = &cn.data;
        if d.len() < 16 {
            return Err(self.err(at, "a channel block too short"));
        }
        let mut f = Field {
            byte: le(d, 4, 4) as usize,
            bit: u32::from(d[3]),
            bits: le(d, 8, 4) as u32,
            vlsd: None,
            data_type: d[2],
            linear: None,
        };
        if d[0] == 1 {
            f.vlsd = Some(cn.links.get(5).copied().unwrap_or(0));
        }
        f.linear = self.linear(cn.links.get(4).copied().unwrap_or(0))?;
        Ok(f)
    }

    /// The CAN bus-logging layout of a channel group, or `None` for another group.
    fn can_group(&mut self, first_cn: u64) -> Result<Option<CanGroup>, LogError> {
        let mut g = CanGroup::default();
        let mut found = false;
        let mut at = first_cn;
        let mut chain = Chain::default();
        while at != 0 {
            chain.visit(self, at)?;
            let cn = self.block(at, 256)?;
            let name = self.text(cn.links.get(2).copied().unwrap_or(0))?;
            if cn.data.first().is_some_and(|&t| t == 2 || t == 3) {
                g.time = Some(self.field(&cn, at)?);
            }
            if name == "CAN_DataFrame" {
                found = true;
                let mut child = cn.links.get(1).copied().unwrap_or(0);
                let mut children = Chain::default();
                while child != 0 {
                    children.visit(self, child)?;
                    let c = self.block(child, 256)?;
                    let cname = self.text(c.links.get(2).copied().unwrap_or(0))?;
                    let f = self.field(&c, child)?;
                    match cname.rsplit('.').next().unwrap_or("") {
                        "ID" => g.id = Some(f),
                        "IDE" => g.ide = Some(f),
                        "DLC" => g.dlc = Some(f),
                        "DataLength" => g.len = Some(f),
                        "DataBytes" => g.data = Some(f),
                        "BusChannel" => g.channel = Some(f),
                        _ => {}
                    }
                    child = c.links.first().copied().unwrap_or(0);
                }
            }
            at = cn.links.first().copied().unwrap_or(0);
        }
        if !found {
            return Ok(None);
        }
        if g.time.is_none() || g.id.is_none() || g.data.is_none() {
            return Err(self.err(
                first_cn,
                "a CAN_DataFrame group without its time, ID or DataBytes",
            ));
        }
        if let Some(sd) = g.data.as_ref().and_then(|d| d.vlsd) {
            let mut bytes = Vec::new();
            self.data_chunks(sd, &mut |c| {
                if bytes.len() as u64 + c.len() as u64 > MAX_SD_BYTES {
                    return Err(format!(
                        "variable-length data over {} MiB",
                        MAX_SD_BYTES >> 20
                    ));
                }
                bytes.extend_from_slice(c);
                Ok(())
            })?;
            g.sd = bytes;
        }
        Ok(Some(g))
    }
}

impl Reader<'_> {
    /// The data of the data block at `at` (`DT`, `SD`, `RD`, `DZ`, or a `DL`/`HL` list of them)
    /// handed to `each` in pieces of at most 1 MiB, in order.
    fn data_chunks(
        &mut self,
        at: u64,
        each: &mut dyn FnMut(&[u8]) -> Result<(), String>,
    ) -> Result<(), LogError> {
        if at == 0 {
            return Ok(());
        }
        let b = self.block(at, 0)?;
        match &b.id {
            b"##DT" | b"##SD" | b"##RD" | b"##DV" => {
                let mut head = [0u8; 24];
                self.read_at(at, &mut head)?;
                let len = le(&head, 8, 8) - 24 - 8 * b.links.len() as u64;
                let mut pos = at + 24 + 8 * b.links.len() as u64;
                let end = pos + len;
                let mut buf = vec![0u8; (1 << 20).min(len as usize)];
                while pos < end {
                    let n = ((end - pos) as usize).min(buf.len());
                    self.read_at(pos, &mut buf[..n])?;
                    each(&buf[..n]).map_err(|w| self.err(pos, w))?;
                    pos += n as u64;
                }
                Ok(())
            }
            b"##DZ" => {
                let data = self.inflate(at)?;
                for c in data.chunks(1 << 20) {
                    each(c).map_err(|w| self.err(at, w))?;
                }
                Ok(())
            }
            b"##HL" => {
                let first = b.links.first().copied().unwrap_or(0);
                self.data_chunks(first, each)
            }
            b"##DL" => {
                let mut list = Some(b);
                let mut chain = Chain::default();
                let mut here = at;
                while let Some(dl) = list.take() {
                    chain.visit(self, here)?;
                    for &block in dl.links.iter().skip(1) {
                        self.data_chunks(block, each)?;
                    }
                    here = dl.links.first().copied().unwrap_or(0);
                    if here != 0 {
                        list = Some(self.block(here, 0)?);
                    }
                }
                Ok(())
            }
            id => Err(self.err(
                at,
                format!(
                    "a `{}` block where data was expected",
                    String::from_utf8_lossy(id)
                ),
            )),
        }
    }

    /// A `DZ` block's data, inflated and, if it was transposed, put back in record order.
    fn inflate(&mut self, at: u64) -> Result<Vec<u8>, LogError> {
        let b = self.block(at, MAX_ZIPPED_BYTES + 24)?;
        let d = &b.data;
        if d.len() < 24 {
            return Err(self.err(at, "a DZ block too short"));
        }
        let (zip_type, columns) = (d[2], le(d, 4, 4) as usize);
        let (original, zipped) = (le(d, 8, 8), le(d, 16, 8));
        if original > MAX_ZIPPED_BYTES || zipped > (d.len() - 24) as u64 {
            return Err(self.err(
                at,
                format!("a DZ block of {zipped} bytes inflating to {original}"),
            ));
        }
        let data = miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(
            &d[24..24 + zipped as usize],
            original as usize,
        )
        .map_err(|e| self.err(at, format!("a DZ block does not inflate: {e}")))?;
        if data.len() as u64 != original {
            return Err(self.err(at, "a DZ block inflates to another length than it says"));
        }
        match zip_type {
            0 => Ok(data),
            1 if columns > 0 => {
                let rows = data.len() / columns;
                let mut out = data.clone();
                for col in 0..columns {
                    for row in 0..rows {
                        out[row * columns + col] = data[col * rows + row];
                    }
                }
                Ok(out)
            }
            t => Err(self.err(at, format!("DZ zip type {t} (0 or 1 read)"))),
        }
    }
}

/// An unsigned field of a record (up to 64 bits, little-endian).
fn unsigned(rec: &[u8], f: &Field) -> Option<u64> {
    let bits = f.bit + f.bits;
    if f.bits == 0 || bits > 64 {
        return None;
    }
    let bytes = bits.div_ceil(8) as usize;
    let raw = le(rec.get(f.byte..f.byte + bytes)?, 0, bytes) >> f.bit;
    Some(if f.bits == 64 {
        raw
    } else {
        raw & ((1u64 << f.bits) - 1)
    })
}

/// The master time, s.
fn seconds(rec: &[u8], f: &Field) -> Option<f64> {
    let raw = match (f.data_type, f.bits) {
        (4, 64) => f64::from_bits(le(rec.get(f.byte..f.byte + 8)?, 0, 8)),
        (4, 32) => f64::from(f32::from_bits(le(rec.get(f.byte..f.byte + 4)?, 0, 4) as u32)),
        (0, _) => unsigned(rec, f)? as f64,
        _ => return None,
    };
    Some(match f.linear {
        Some((offset, factor)) => offset + factor * raw,
        None => raw,
    })
}

/// The frame in a record of a CAN group, or what is wrong with it.
fn frame_of(rec: &[u8], g: &CanGroup, start_ns: u64) -> Result<BusFrame, String> {
    let (time, id, data) = (
        g.time.as_ref().ok_or("no time")?,
        g.id.as_ref().ok_or("no ID")?,
        g.data.as_ref().ok_or("no DataBytes")?,
    );
    let t = seconds(rec, time)
        .filter(|t| t.is_finite() && *t >= 0.0)
        .ok_or("a time that is not a time")?;
    let raw = unsigned(rec, id).ok_or("an ID outside its record")? as u32;
    let extended = match &g.ide {
        Some(f) => unsigned(rec, f).ok_or("an IDE outside its record")? != 0,
        None => raw & 0x8000_0000 != 0 || raw & 0x1FFF_FFFF > 0x7FF,
    };
    let id_value = raw & 0x1FFF_FFFF;
    let bytes: &[u8] = match data.vlsd {
        Some(_) => {
            let at = unsigned(rec, data).ok_or("a DataBytes offset outside its record")? as usize;
            let n = le(
                g.sd.get(at..at + 4)
                    .ok_or("a DataBytes offset past its data")?,
                0,
                4,
            ) as usize;
            g.sd.get(at + 4..at + 4 + n)
                .ok_or("DataBytes past their data")?
        }
        None => {
            let n = (data.bits / 8) as usize;
            rec.get(data.byte..data.byte + n)
                .ok_or("DataBytes outside the record")?
        }
    };
    let len = match (&g.len, &g.dlc) {
        (Some(f), _) => unsigned(rec, f).ok_or("a DataLength outside its record")? as usize,
        (None, Some(f)) => {
            usize::from(fd_length(unsigned(rec, f).unwrap_or(0).min(15) as u8).unwrap_or(0))
        }
        (None, None) => bytes.len(),
    };
    let len = len.min(bytes.len()).min(64);
    crate::frame_length(len)?;
    let mut f = BusFrame::new(
        start_ns.saturating_add((t * 1e9).round() as u64),
        id_value,
        extended,
        &bytes[..len],
    );
    if let Some(c) = &g.channel {
        f.channel = unsigned(rec, c).unwrap_or(0).min(u64::from(u16::MAX)) as u16;
    }
    if !extended && id_value > 0x7FF {
        return Err(format!("an 11-bit identifier 0x{id_value:X}"));
    }
    Ok(f)
}

/// One channel group of a data group: its record id, record size (None: variable length, VLSD),
/// and its CAN layout if it is a bus-logging group.
struct Group {
    record_id: u64,
    size: Option<usize>,
    can: Option<CanGroup>,
}

/// Streams the CAN data frames of the MF4 file at `path` to `each`; the number of frames.
pub fn for_each(
    path: &Path,
    file: std::fs::File,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
) -> Result<u64, LogError> {
    let size = file
        .metadata()
        .map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .len();
    let mut r = Reader {
        path,
        file,
        size,
        blocks: 0,
    };
    let mut id = [0u8; 64];
    r.read_at(0, &mut id)?;
    if !(id.starts_with(b"MDF     ") || id.starts_with(b"UnFinMF ")) || &id[8..10] != b"4." {
        return Err(r.err(0, "not an MDF 4 file (`MDF     4.xx` identification)"));
    }
    let hd = r.block(64, 64)?;
    if &hd.id != b"##HD" {
        return Err(r.err(64, "no header block at byte 64"));
    }
    let start_ns = le(&hd.data, 0, 8);
    let mut frames = 0u64;
    let mut bus_groups = 0;
    let mut dg_at = hd.links.first().copied().unwrap_or(0);
    let mut dgs = Chain::default();
    while dg_at != 0 {
        dgs.visit(&r, dg_at)?;
        let dg = r.block(dg_at, 8)?;
        let groups = data_group(&mut r, &dg, dg_at)?;
        bus_groups += groups.iter().filter(|g| g.can.is_some()).count();
        if groups.iter().any(|g| g.can.is_some()) {
            frames += records(&mut r, &dg, dg_at, &groups, start_ns, each)?;
        }
        dg_at = dg.links.first().copied().unwrap_or(0);
    }
    if bus_groups == 0 {
        return Err(r.err(
            64,
            "no CAN bus logging (no `CAN_DataFrame` channel group) in the file",
        ));
    }
    Ok(frames)
}

/// The channel groups of a data group.
fn data_group(r: &mut Reader<'_>, dg: &Block, at: u64) -> Result<Vec<Group>, LogError> {
    let mut groups = Vec::new();
    let mut cg_at = dg.links.get(1).copied().unwrap_or(0);
    let mut chain = Chain::default();
    while cg_at != 0 {
        chain.visit(r, cg_at)?;
        let cg = r.block(cg_at, 64)?;
        if cg.data.len() < 32 {
            return Err(r.err(cg_at, "a channel group block too short"));
        }
        let flags = le(&cg.data, 16, 2);
        let size = le(&cg.data, 24, 4) as usize + le(&cg.data, 28, 4) as usize;
        groups.push(Group {
            record_id: le(&cg.data, 0, 8),
            size: (flags & 1 == 0).then_some(size),
            can: if flags & 1 == 0 {
                r.can_group(cg.links.get(1).copied().unwrap_or(0))?
            } else {
                None
            },
        });
        cg_at = cg.links.first().copied().unwrap_or(0);
        if groups.len() > 65_536 {
            return Err(r.err(at, "more than 65536 channel groups in a data group"));
        }
    }
    Ok(groups)
}

/// Streams a data group's records, handing the CAN groups' frames to `each`.
fn records(
    r: &mut Reader<'_>,
    dg: &Block,
    at: u64,
    groups: &[Group],
    start_ns: u64,
    each: &mut dyn FnMut(&BusFrame) -> Result<(), LogError>,
) -> Result<u64, LogError> {
    let id_size = usize::from(dg.data.first().copied().unwrap_or(0));
    if !matches!(id_size, 0 | 1 | 2 | 4 | 8) || (id_size == 0 && groups.len() != 1) {
        return Err(r.err(
            at,
            format!(
                "record ids of {id_size} bytes for {} channel groups",
                groups.len()
            ),
        ));
    }
    let mut pending: Vec<u8> = Vec::new();
    let mut frames = 0u64;
    let mut failed: Option<LogError> = None;
    let data_at = dg.links.get(2).copied().unwrap_or(0);
    let result = r.data_chunks(data_at, &mut |chunk| {
        pending.extend_from_slice(chunk);
        let mut pos = 0;
        loop {
            let rest = &pending[pos..];
            let (group, head) = if id_size == 0 {
                (&groups[0], 0)
            } else {
                if rest.len() < id_size {
                    break;
                }
                let rid = le(rest, 0, id_size);
                let g = groups
                    .iter()
                    .find(|g| g.record_id == rid)
                    .ok_or(format!("a record of the unknown id {rid}"))?;
                (g, id_size)
            };
            let body = match group.size {
                Some(n) => n,
                None => {
                    if rest.len() < head + 4 {
                        break;
                    }
                    4 + le(rest, head, 4) as usize
                }
            };
            if body > MAX_ZIPPED_BYTES as usize {
                return Err(format!("a record of {body} bytes"));
            }
            if rest.len() < head + body {
                break;
            }
            if let Some(can) = &group.can {
                let f = frame_of(&rest[head..head + body], can, start_ns)?;
                frames += 1;
                if let Err(e) = each(&f) {
                    failed = Some(e);
                    return Err(String::new());
                }
            }
            pos += head + body;
        }
        pending.drain(..pos);
        Ok(())
    });
    match (result, failed) {
        (_, Some(e)) | (Err(e), None) => Err(e),
        (Ok(()), None) => Ok(frames),
    }
}
