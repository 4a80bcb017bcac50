//! The log writer thread: takes the records and documents from the ring and the side channel,
//! writes them to the MCAP and candump files, flushes them twice a second and syncs them every
//! [`crate::SYNC_INTERVAL`], and closes them when the run ends.

use super::*;
use recd_vehicle::mf4::Mf4Writer;
use recd_vehicle::BusFrame;

struct Mcap {
    path: PathBuf,
    w: McapStream<BufWriter<File>>,
    ch_tx: u16,
    ch_rx: u16,
    ch_plant: u16,
    ch_status: u16,
    ch_state: u16,
    ch_json: BTreeMap<&'static str, u16>,
    json_schema: u16,
    seq: u32,
}

fn mcap_err(path: &Path, source: McapWriteError) -> LogError {
    LogError::McapWrite {
        path: path.to_path_buf(),
        source,
    }
}

/// Uncompressed size at which a chunk closes (it also closes at every crash-safety flush).
const CHUNK_BYTES: usize = 1 << 20;

impl Mcap {
    /// Writes the header, every schema of [`TOPICS`] and the channels of those not declared on
    /// demand, in the table's order.
    fn open(path: PathBuf, file: File) -> Result<Self, LogError> {
        let e = |err| mcap_err(&path, err);
        let mut w = McapStream::new(BufWriter::with_capacity(1 << 20, file), "recd", CHUNK_BYTES)
            .map_err(e)?;
        let mut schemas: Vec<(&str, u16)> = Vec::new();
        for t in &TOPICS {
            if !schemas.iter().any(|(name, _)| *name == t.schema.name) {
                let s = &t.schema;
                let id = w
                    .add_schema(s.name, s.encoding, s.data.as_bytes())
                    .map_err(e)?;
                schemas.push((s.name, id));
            }
        }
        let schema_id = |s: &Schema| {
            schemas
                .iter()
                .find(|(name, _)| *name == s.name)
                .map_or(0, |(_, id)| *id)
        };
        let mut channels = [0u16; TOPICS.len()];
        for (k, t) in TOPICS.iter().enumerate().filter(|(_, t)| !t.on_demand) {
            let s = schema_id(&t.schema);
            channels[k] = if t.bulk {
                w.add_bulk_channel(s, t.name, t.message_encoding)
            } else {
                w.add_channel(s, t.name, t.message_encoding)
            }
            .map_err(e)?;
        }
        let channel = |topic: Topic| {
            TOPICS
                .iter()
                .position(|t| *t == topic)
                .map_or(0, |k| channels[k])
        };
        Ok(Self {
            ch_tx: channel(topics::HOST_TO_FIRMWARE),
            ch_rx: channel(topics::FIRMWARE_TO_HOST),
            ch_plant: channel(topics::PLANT),
            ch_status: channel(topics::FW_STATUS),
            ch_state: channel(topics::FW_STATE),
            ch_json: BTreeMap::new(),
            json_schema: schema_id(&schema::JSON),
            seq: 0,
            w,
            path,
        })
    }

    fn write(
        &mut self,
        channel_id: u16,
        t_us: u64,
        wall_ns: u64,
        data: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), LogError> {
        self.seq = self.seq.wrapping_add(1);
        self.w
            .message(channel_id, self.seq, t_us * 1000, wall_ns, data)
            .map_err(|e| mcap_err(&self.path, e))
    }
}

/// The files the writer thread is handed, opened.
pub(crate) struct Files {
    pub mcap: Option<(PathBuf, File)>,
    pub candump: Option<(PathBuf, File)>,
    pub mf4: Option<(PathBuf, Mf4Writer)>,
    pub tap: Option<Box<dyn Tap>>,
}

struct Sinks {
    mcap: Option<Mcap>,
    candump: Option<(PathBuf, BufWriter<File>)>,
    mf4: Option<(PathBuf, Mf4Writer)>,
    tap: Option<Box<dyn Tap>>,
    /// A plant message's bytes, reused.
    plant_bytes: Vec<u8>,
    stats: LogStats,
    line: String,
    last_state: StateChanges,
    iface: String,
    epoch_ns: u64,
}

impl Sinks {
    /// A frame into the MF4, if there is one.
    fn mf4_frame(&mut self, t_ns: u64, dir: Dir, frame: &firmware::Frame) -> Result<(), LogError> {
        if let Some((p, w)) = self.mf4.as_mut() {
            let data = &frame.data[..usize::from(frame.len)];
            let f = BusFrame::new(t_ns, u32::from(frame.id.raw()), false, data);
            w.frame(&f, dir == Dir::HostToFirmware)
                .map_err(|e| io_err(p, e))?;
        }
        Ok(())
    }

    /// A plant state into the MF4, if there is one (its bytes are the MCAP message's).
    fn mf4_plant(&mut self, t_ns: u64, plant: &PlantRecord) -> Result<(), LogError> {
        if let Some((p, w)) = self.mf4.as_mut() {
            self.plant_bytes.clear();
            ros1::plant(&mut self.plant_bytes, plant);
            w.plant_le_bytes(t_ns, &self.plant_bytes)
                .map_err(|e| io_err(p, e))?;
        }
        Ok(())
    }

    fn record(&mut self, r: &Record, wall_ns: u64) -> Result<(), LogError> {
        self.write_record(r, wall_ns)?;
        if let Some(tap) = self.tap.as_mut() {
            tap.record(r);
        }
        Ok(())
    }

    fn write_record(&mut self, r: &Record, wall_ns: u64) -> Result<(), LogError> {
        let (mcap, candump, stats, line, last_state, iface, epoch_ns) = (
            &mut self.mcap,
            &mut self.candump,
            &mut self.stats,
            &mut self.line,
            &mut self.last_state,
            &self.iface,
            self.epoch_ns,
        );
        match r {
            Record::Frame {
                t_us,
                dir,
                frame,
                rx_ns,
            } => {
                if let Some(m) = mcap.as_mut() {
                    let ch = if *dir == Dir::HostToFirmware {
                        m.ch_tx
                    } else {
                        m.ch_rx
                    };
                    let publish = if *rx_ns != 0 { *rx_ns } else { wall_ns };
                    m.write(ch, *t_us, publish, |b| ros1::can_frame(b, frame))?;
                    stats.mcap_messages += 1;
                }
                if let Some((p, w)) = candump.as_mut() {
                    line.clear();
                    candump::write_line(line, epoch_ns + t_us * 1000, iface, frame);
                    w.write_all(line.as_bytes()).map_err(|e| io_err(p, e))?;
                    stats.candump_lines += 1;
                }
                self.mf4_frame(epoch_ns + t_us * 1000, *dir, frame)?;
            }
            Record::Plant { t_us, plant } => {
                if let Some(m) = mcap.as_mut() {
                    m.write(m.ch_plant, *t_us, wall_ns, |b| ros1::plant(b, plant))?;
                    stats.mcap_messages += 1;
                }
                self.mf4_plant(epoch_ns + t_us * 1000, plant)?;
            }
            Record::Status { t_us, status } => {
                if let Some(m) = mcap.as_mut() {
                    m.write(m.ch_status, *t_us, wall_ns, |b| ros1::status(b, status))?;
                    stats.mcap_messages += 1;
                }
            }
            Record::StateChange {
                t_us,
                from,
                to,
                faults,
            } => {
                if !last_state.admit(*to) {
                    return Ok(());
                }
                if let Some(m) = mcap.as_mut() {
                    m.write(m.ch_state, *t_us, wall_ns, |b| {
                        ros1::state_change(b, *from, *to, *faults);
                    })?;
                    stats.mcap_messages += 1;
                }
            }
        }
        Ok(())
    }

    fn json(&mut self, doc: &JsonDoc, wall_ns: u64) -> Result<(), LogError> {
        let (mcap, stats, topic, json) = (&mut self.mcap, &mut self.stats, doc.topic, &doc.json);
        if let Some(m) = mcap.as_mut() {
            let id = match m.ch_json.get(topic) {
                Some(id) => *id,
                None => {
                    let id =
                        m.w.add_channel(m.json_schema, topic, "json")
                            .map_err(|e| mcap_err(&m.path, e))?;
                    m.ch_json.insert(topic, id);
                    id
                }
            };
            m.write(id, 0, wall_ns, |b| b.extend_from_slice(json.as_bytes()))?;
            stats.mcap_messages += 1;
        }
        if let Some(tap) = self.tap.as_mut() {
            tap.document(topic, json);
        }
        Ok(())
    }
}

fn wall_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
        .as_nanos() as u64
}

pub(crate) fn writer_thread(
    mut records: rtrb::Consumer<Record>,
    json_rx: Receiver<JsonDoc>,
    done: &AtomicBool,
    files: Files,
    iface: String,
    epoch_ns: u64,
) -> Result<LogStats, LogError> {
    let mut sinks = Sinks {
        mcap: match files.mcap {
            Some((p, f)) => Some(Mcap::open(p, f)?),
            None => None,
        },
        candump: files
            .candump
            .map(|(p, f)| (p, BufWriter::with_capacity(1 << 20, f))),
        mf4: files.mf4,
        tap: files.tap,
        plant_bytes: Vec::with_capacity(128),
        stats: LogStats::default(),
        line: String::with_capacity(64),
        last_state: StateChanges::default(),
        iface,
        epoch_ns,
    };
    let mut docs: std::collections::VecDeque<JsonDoc> = std::collections::VecDeque::new();
    let mut consumed = 0u64;
    let mut last_flush = Instant::now();
    let mut last_sync = Instant::now();
    loop {
        // Seen before looking at the ring: if set, every push happened before this load.
        let finishing = done.load(Ordering::Acquire);
        docs.extend(json_rx.try_iter());
        let wall_ns = wall_now_ns();
        while docs.front().is_some_and(|d| d.position <= consumed) {
            if let Some(d) = docs.pop_front() {
                sinks.json(&d, wall_ns)?;
            }
        }
        let available = records.slots() as u64;
        let take = match docs.front() {
            Some(d) => available.min(d.position - consumed),
            None => available,
        };
        if take > 0 {
            if let Ok(chunk) = records.read_chunk(take as usize) {
                let (a, b) = chunk.as_slices();
                for r in a.iter().chain(b) {
                    sinks.record(r, wall_ns)?;
                }
                chunk.commit_all();
                consumed += take;
            }
        } else if finishing {
            break;
        } else {
            std::thread::sleep(Duration::from_millis(1));
        }
        if last_flush.elapsed() >= Duration::from_millis(500) {
            flush(&mut sinks.mcap, &mut sinks.candump)?;
            last_flush = Instant::now();
            if last_sync.elapsed() >= SYNC_INTERVAL {
                let mcap = sinks
                    .mcap
                    .as_ref()
                    .map(|m| (&m.path, m.w.get_ref().get_ref()));
                let candump = sinks.candump.as_ref().map(|(p, w)| (p, w.get_ref()));
                durable::sync_data(mcap.into_iter().chain(candump))?;
                last_sync = Instant::now();
            }
        }
    }
    // Documents sent after the last record (the summary).
    docs.extend(json_rx.try_iter());
    let wall_ns = wall_now_ns();
    for d in docs {
        sinks.json(&d, wall_ns)?;
    }
    finish_sinks(sinks)
}

/// The files closed, synced and in their folders on the disk; the run's counts.
fn finish_sinks(mut sinks: Sinks) -> Result<LogStats, LogError> {
    let mut stats = sinks.stats;
    if let Some((p, w)) = sinks.mf4.take() {
        w.finish().map_err(|e| io_err(&p, e))?;
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => std::path::Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    flush(&mut None, &mut sinks.candump)?;
    if let Some((p, w)) = &sinks.candump {
        durable::finish_file(p, w.get_ref())?;
    }
    if let Some(m) = sinks.mcap {
        let out = m.w.finish().map_err(|e| mcap_err(&m.path, e))?;
        let file = out
            .into_inner()
            .map_err(|e| io_err(&m.path, e.into_error()))?;
        durable::finish_file(&m.path, &file)?;
        stats.mcap_bytes = file.metadata().map(|md| md.len()).unwrap_or(0);
    }
    Ok(stats)
}

fn flush(
    mcap: &mut Option<Mcap>,
    candump: &mut Option<(PathBuf, BufWriter<File>)>,
) -> Result<(), LogError> {
    if let Some(m) = mcap {
        // Closes the chunk and flushes the file: everything so far survives a crash.
        m.w.flush().map_err(|e| mcap_err(&m.path, e))?;
    }
    if let Some((p, w)) = candump {
        w.flush().map_err(|e| io_err(p, e))?;
    }
    Ok(())
}
