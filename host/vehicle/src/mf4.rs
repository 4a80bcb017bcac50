//! ASAM MDF 4.10 files for asammdf, CANape and Vector's tools: the bus traffic as CAN bus
//! logging (ASAM MDF bus-logging: a `CAN_DataFrame` channel group) and, optionally, the plant's
//! signals as a second channel group with their units.
//!
//! Layout: the identification block, the header (`HD`) with one file-history entry (`FH`), and
//! one data group per channel group, each with its data in one `DT` block. The frame group is
//! flagged as a bus event (`cg_flags` bus event | plain bus event), its acquisition source a bus
//! source of type CAN, and holds the master `Timestamp` (float64 s from the header's start
//! time) and the composed `CAN_DataFrame` with `CAN_DataFrame.BusChannel`, `.ID` (29 bits),
//! `.IDE`, `.DLC`, `.DataLength`, `.Dir` and `.DataBytes` (8 bytes, or 64 when the writer is made
//! for CAN FD), the channel names asammdf's `extract_bus_logging` looks up. The plant group holds
//! `Timestamp` and one float32 channel per signal, each with its unit.
//!
//! The records are streamed to temporary files beside the output (memory stays constant) and
//! the file is assembled when [`Mf4Writer::finish`] knows the counts: the metadata, then the two
//! data blocks copied after it; it is written to a temporary name and renamed over the output,
//! so an interrupted conversion leaves no half file.

use crate::{fd_length, BusFrame};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// One float channel of the plant group: its name and unit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FloatChannel {
    /// Channel name.
    pub name: String,
    /// Its unit (`m/s`, `Ω`, … ; empty for none).
    pub unit: String,
}

/// A streaming MF4 writer.
pub struct Mf4Writer {
    out: PathBuf,
    dir: PathBuf,
    start_ns: u64,
    data_bytes: usize,
    frames: BufWriter<tempfile::NamedTempFile>,
    frame_count: u64,
    plant: Option<(Vec<FloatChannel>, BufWriter<tempfile::NamedTempFile>)>,
    plant_count: u64,
    record: Vec<u8>,
}

fn scratch(dir: &Path) -> std::io::Result<BufWriter<tempfile::NamedTempFile>> {
    let f = tempfile::Builder::new()
        .prefix(".recd-mf4-")
        .tempfile_in(dir)?;
    Ok(BufWriter::with_capacity(1 << 16, f))
}

/// The metadata being assembled: blocks appended at 8-byte boundaries, links patched later.
struct Blocks(Vec<u8>);

impl Blocks {
    /// Appends a block; its address.
    fn put(&mut self, id: &[u8; 4], links: usize, data: &[u8]) -> u64 {
        while !self.0.len().is_multiple_of(8) {
            self.0.push(0);
        }
        let at = self.0.len() as u64;
        let len = 24 + 8 * links + data.len();
        self.0.extend_from_slice(b"##");
        self.0.extend_from_slice(&id[2..]);
        self.0.extend_from_slice(&[0; 4]);
        self.0.extend_from_slice(&(len as u64).to_le_bytes());
        self.0.extend_from_slice(&(links as u64).to_le_bytes());
        self.0.resize(self.0.len() + 8 * links, 0);
        self.0.extend_from_slice(data);
        at
    }

    fn link(&mut self, block: u64, index: usize, target: u64) {
        let at = block as usize + 24 + 8 * index;
        self.0[at..at + 8].copy_from_slice(&target.to_le_bytes());
    }

    /// A text block (NUL-terminated, padded to 8 bytes); its address.
    fn text(&mut self, id: &[u8; 4], text: &str) -> u64 {
        let mut data = text.as_bytes().to_vec();
        data.push(0);
        while !(24 + data.len()).is_multiple_of(8) {
            data.push(0);
        }
        self.put(id, 0, &data)
    }

    /// A channel: (name, type, sync, data type, byte offset, bit offset, bit count, unit).
    #[allow(clippy::too_many_arguments)]
    fn channel(
        &mut self,
        name: &str,
        cn_type: u8,
        sync: u8,
        data_type: u8,
        byte_offset: u32,
        bit_offset: u8,
        bit_count: u32,
        unit: &str,
    ) -> u64 {
        let name_at = self.text(b"##TX", name);
        let unit_at = (!unit.is_empty()).then(|| self.text(b"##TX", unit));
        let mut d = vec![cn_type, sync, data_type, bit_offset];
        d.extend_from_slice(&byte_offset.to_le_bytes());
        d.extend_from_slice(&bit_count.to_le_bytes());
        d.extend_from_slice(&[0; 8]); // flags, invalidation bit position
        d.extend_from_slice(&[0, 0, 0, 0]); // precision, reserved, attachment count
        d.extend_from_slice(&[0; 48]); // value range, limits, extended limits
        let at = self.put(b"##CN", 8, &d);
        self.link(at, 2, name_at);
        if let Some(u) = unit_at {
            self.link(at, 6, u);
        }
        at
    }

    /// A channel group with `channels` chained in order; its address.
    fn group(&mut self, cycles: u64, flags: u16, record_bytes: u32, channels: &[u64]) -> u64 {
        let mut d = Vec::with_capacity(32);
        d.extend_from_slice(&0u64.to_le_bytes());
        d.extend_from_slice(&cycles.to_le_bytes());
        d.extend_from_slice(&flags.to_le_bytes());
        d.extend_from_slice(&u16::from(b'.').to_le_bytes());
        d.extend_from_slice(&[0; 4]);
        d.extend_from_slice(&record_bytes.to_le_bytes());
        d.extend_from_slice(&0u32.to_le_bytes());
        let at = self.put(b"##CG", 6, &d);
        self.chain(channels);
        if let Some(&first) = channels.first() {
            self.link(at, 1, first);
        }
        at
    }

    /// Links each channel to the next.
    fn chain(&mut self, channels: &[u64]) {
        for w in channels.windows(2) {
            self.link(w[0], 0, w[1]);
        }
    }
}

const FLAG_CG_BUS_EVENT: u16 = 1 << 1;
const FLAG_CG_PLAIN_BUS_EVENT: u16 = 1 << 2;
const UNSIGNED: u8 = 0;
const REAL: u8 = 4;
const BYTES: u8 = 10;

impl Mf4Writer {
    /// A writer of `out`, times from `start_ns` (ns since the epoch: the header's start time),
    /// data bytes of 8 (`fd` false) or 64, and a plant group of `plant` channels if given.
    pub fn create(
        out: &Path,
        start_ns: u64,
        fd: bool,
        plant: Option<Vec<FloatChannel>>,
    ) -> std::io::Result<Self> {
        let dir = match out.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let plant = match plant {
            Some(ch) => Some((ch, scratch(&dir)?)),
            None => None,
        };
        Ok(Self {
            out: out.to_path_buf(),
            frames: scratch(&dir)?,
            dir,
            start_ns,
            data_bytes: if fd { 64 } else { 8 },
            frame_count: 0,
            plant,
            plant_count: 0,
            record: Vec::with_capacity(128),
        })
    }

    fn seconds(&self, t_ns: u64) -> f64 {
        // The difference first: ns since the epoch as a float keep only ~256 ns.
        (i128::from(t_ns) - i128::from(self.start_ns)) as f64 * 1e-9
    }

    /// Appends a frame (`tx`: sent by the logging node).
    pub fn frame(&mut self, f: &BusFrame, tx: bool) -> std::io::Result<()> {
        let len = usize::from(f.len).min(self.data_bytes);
        let dlc = if f.fd {
            (0u8..16)
                .find(|&d| fd_length(d).is_some_and(|l| usize::from(l) >= len))
                .unwrap_or(15)
        } else {
            len as u8
        };
        self.record.clear();
        self.record
            .extend_from_slice(&self.seconds(f.time_ns).to_le_bytes());
        self.record.push(f.channel.min(255) as u8);
        self.record.extend_from_slice(&f.id.to_le_bytes());
        self.record
            .extend_from_slice(&[u8::from(f.extended), dlc, len as u8, u8::from(tx)]);
        self.record.extend_from_slice(&f.data[..self.data_bytes]);
        self.frame_count += 1;
        self.frames.write_all(&self.record)
    }

    /// Appends one sample of every plant channel at `t_ns` (a writer without a plant group, or
    /// a sample of another width, is refused).
    pub fn plant(&mut self, t_ns: u64, values: &[f32]) -> std::io::Result<()> {
        let t = self.seconds(t_ns);
        let Some((channels, w)) = &mut self.plant else {
            return Err(std::io::Error::other("this MF4 writer has no plant group"));
        };
        if values.len() != channels.len() {
            return Err(std::io::Error::other("a plant sample of the wrong width"));
        }
        w.write_all(&t.to_le_bytes())?;
        for v in values {
            w.write_all(&v.to_le_bytes())?;
        }
        self.plant_count += 1;
        Ok(())
    }

    /// Appends one sample of every plant channel at `t_ns` as little-endian float32 bytes (4
    /// per channel: a `recd/PlantState` message's body is one).
    pub fn plant_le_bytes(&mut self, t_ns: u64, bytes: &[u8]) -> std::io::Result<()> {
        let t = self.seconds(t_ns);
        let Some((channels, w)) = &mut self.plant else {
            return Err(std::io::Error::other("this MF4 writer has no plant group"));
        };
        if bytes.len() != 4 * channels.len() {
            return Err(std::io::Error::other("a plant sample of the wrong width"));
        }
        w.write_all(&t.to_le_bytes())?;
        w.write_all(bytes)?;
        self.plant_count += 1;
        Ok(())
    }

    /// The frame group's data group, channel group and channels.
    fn frame_group(&self, b: &mut Blocks) -> u64 {
        let db = self.data_bytes as u32;
        let parent_bits = (1 + 4 + 4 + db) * 8;
        let ts = b.channel("Timestamp", 2, 1, REAL, 0, 0, 64, "s");
        let parent = b.channel("CAN_DataFrame", 0, 0, BYTES, 8, 0, parent_bits, "");
        let children = [
            b.channel("CAN_DataFrame.BusChannel", 0, 0, UNSIGNED, 8, 0, 8, ""),
            b.channel("CAN_DataFrame.ID", 0, 0, UNSIGNED, 9, 0, 29, ""),
            b.channel("CAN_DataFrame.IDE", 0, 0, UNSIGNED, 13, 0, 1, ""),
            b.channel("CAN_DataFrame.DLC", 0, 0, UNSIGNED, 14, 0, 4, ""),
            b.channel("CAN_DataFrame.DataLength", 0, 0, UNSIGNED, 15, 0, 8, ""),
            b.channel("CAN_DataFrame.Dir", 0, 0, UNSIGNED, 16, 0, 1, ""),
            b.channel("CAN_DataFrame.DataBytes", 0, 0, BYTES, 17, 0, db * 8, ""),
        ];
        b.chain(&children);
        b.link(parent, 1, children[0]);
        let record = 17 + db;
        let flags = FLAG_CG_BUS_EVENT | FLAG_CG_PLAIN_BUS_EVENT;
        let cg = b.group(self.frame_count, flags, record, &[ts, parent]);
        let acq = b.text(b"##TX", "CAN");
        let (si_name, si_path) = (b.text(b"##TX", "CAN"), b.text(b"##TX", "recd"));
        // Source: bus (2), CAN (2).
        let si = b.put(b"##SI", 3, &[2, 2, 0, 0, 0, 0, 0, 0]);
        b.link(si, 0, si_name);
        b.link(si, 1, si_path);
        b.link(cg, 2, acq);
        b.link(cg, 3, si);
        let dg = b.put(b"##DG", 4, &[0; 8]);
        b.link(dg, 1, cg);
        dg
    }

    /// The plant's data group, if it has one.
    fn plant_group(&self, b: &mut Blocks) -> Option<u64> {
        let (channels, _) = self.plant.as_ref()?;
        let mut cns = vec![b.channel("Timestamp", 2, 1, REAL, 0, 0, 64, "s")];
        for (i, c) in channels.iter().enumerate() {
            cns.push(b.channel(&c.name, 0, 0, REAL, 8 + 4 * i as u32, 0, 32, &c.unit));
        }
        let record = 8 + 4 * channels.len() as u32;
        let cg = b.group(self.plant_count, 0, record, &cns);
        let acq = b.text(b"##TX", "plant");
        b.link(cg, 2, acq);
        let dg = b.put(b"##DG", 4, &[0; 8]);
        b.link(dg, 1, cg);
        Some(dg)
    }

    /// Writes the file; the frames written.
    pub fn finish(self) -> std::io::Result<u64> {
        let mut b = Blocks(Vec::with_capacity(8192));
        let mut id = Vec::with_capacity(64);
        id.extend_from_slice(b"MDF     4.10    recd    ");
        id.extend_from_slice(&[0; 4]);
        id.extend_from_slice(&410u16.to_le_bytes());
        id.resize(64, 0);
        b.0.extend_from_slice(&id);
        let mut hd = Vec::with_capacity(32);
        hd.extend_from_slice(&self.start_ns.to_le_bytes());
        hd.extend_from_slice(&[0; 24]); // tz, dst, flags, start angle and distance
        let hd_at = b.put(b"##HD", 6, &hd);
        let mut fh = self.start_ns.to_le_bytes().to_vec();
        fh.extend_from_slice(&[0; 8]);
        let fh_at = b.put(b"##FH", 2, &fh);
        let comment = format!(
            "<FHcomment><TX>written by recd</TX><tool_id>recd</tool_id><tool_vendor>recd</tool_vendor><tool_version>{}</tool_version></FHcomment>",
            env!("CARGO_PKG_VERSION")
        );
        let md = b.text(b"##MD", &comment);
        b.link(fh_at, 1, md);
        b.link(hd_at, 1, fh_at);
        let dg_frames = self.frame_group(&mut b);
        let dg_plant = self.plant_group(&mut b);
        b.link(hd_at, 0, dg_frames);
        if let Some(p) = dg_plant {
            b.link(dg_frames, 0, p);
        }
        let frame_count = self.frame_count;
        let Self {
            out,
            dir,
            frames,
            plant,
            ..
        } = self;
        let mut sources = vec![(dg_frames, frames.into_inner().map_err(|e| e.into_error())?)];
        if let (Some(dg), Some((_, w))) = (dg_plant, plant) {
            sources.push((dg, w.into_inner().map_err(|e| e.into_error())?));
        }
        // The data blocks follow the metadata, each at an 8-byte boundary.
        let mut at = b.0.len() as u64;
        let mut sizes = Vec::new();
        for (dg, tmp) in &sources {
            at = at.div_ceil(8) * 8;
            let len = tmp.as_file().metadata()?.len();
            b.link(*dg, 2, at);
            sizes.push((at, len));
            at += 24 + len;
        }
        let mut file = tempfile::Builder::new()
            .prefix(".recd-")
            .suffix(".tmp")
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .tempfile_in(&dir)?;
        let mut w = BufWriter::with_capacity(1 << 16, &mut file);
        w.write_all(&b.0)?;
        let mut pos = b.0.len() as u64;
        for ((start, len), (_, tmp)) in sizes.iter().zip(&sources) {
            w.write_all(&vec![0u8; (start - pos) as usize])?;
            w.write_all(b"##DT\0\0\0\0")?;
            w.write_all(&(24 + len).to_le_bytes())?;
            w.write_all(&0u64.to_le_bytes())?;
            let mut src = tmp.reopen()?;
            let copied = std::io::copy(&mut (&mut src).take(*len), &mut w)?;
            if copied != *len {
                return Err(std::io::Error::other("a scratch file shrank"));
            }
            pos = start + 24 + len;
        }
        w.flush()?;
        drop(w);
        file.as_file().sync_all()?;
        file.persist(&out).map_err(|e| e.error)?;
        Ok(frame_count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u64_at(b: &[u8], at: u64) -> u64 {
        let at = at as usize;
        u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
    }

    /// The blocks chain as MDF 4.10 says: ID, HD at 64, HD → DG → CG (its cycle count and record
    /// size) and DG → DT holding exactly the records; every block 8-byte aligned.
    #[test]
    fn blocks_link_as_the_standard_lays_them_out() {
        let dir = tempfile::tempdir().expect("dir");
        let path = dir.path().join("t.mf4");
        let plant = vec![FloatChannel {
            name: "v".into(),
            unit: "m/s".into(),
        }];
        let mut w = Mf4Writer::create(&path, 1_000, false, Some(plant)).expect("create");
        for k in 0..3u64 {
            w.frame(
                &BusFrame::new(1_000 + k * 1_000_000, 0x123, false, &[k as u8; 8]),
                false,
            )
            .expect("frame");
        }
        w.plant(2_000, &[0.5]).expect("plant");
        assert_eq!(w.finish().expect("finish"), 3);
        let b = std::fs::read(&path).expect("read");
        assert_eq!(&b[..16], b"MDF     4.10    ");
        assert_eq!(&b[64..68], b"##HD");
        let dg = u64_at(&b, 64 + 24);
        assert_eq!(&b[dg as usize..dg as usize + 4], b"##DG");
        let cg = u64_at(&b, dg + 24 + 8);
        assert_eq!(&b[cg as usize..cg as usize + 4], b"##CG");
        assert_eq!(u64_at(&b, cg + 24 + 48 + 8), 3, "cycle count");
        let dt = u64_at(&b, dg + 24 + 16);
        assert_eq!(dt % 8, 0);
        assert_eq!(&b[dt as usize..dt as usize + 4], b"##DT");
        assert_eq!(u64_at(&b, dt + 8), 24 + 3 * 25);
        // The second record: time 1 ms, identifier 0x123, payload of ones.
        let r = (dt + 24 + 25) as usize;
        assert_eq!(f64::from_le_bytes(b[r..r + 8].try_into().expect("8")), 1e-3);
        assert_eq!(&b[r + 9..r + 13], &0x123u32.to_le_bytes());
        assert_eq!(&b[r + 17..r + 25], &[1; 8]);
        let plant_dg = u64_at(&b, dg + 24);
        assert_eq!(&b[plant_dg as usize..plant_dg as usize + 4], b"##DG");
        let left: Vec<_> = std::fs::read_dir(dir.path()).expect("dir").collect();
        assert_eq!(left.len(), 1, "scratch files removed");
    }
}
