//! `replay --verify` of an MCAP log in one pass: reading and re-running overlap, and the log is
//! never held whole.

use super::*;

/// Ticks per batch handed from the reading thread to the re-run, at least (2 s of a 1 kHz log,
/// about 150 kB; a batch is cut at the first chunk that takes it past this: a few seconds).
const BATCH_TICKS: usize = 2048;

/// What the re-run is configured with: fixed at the log's first frame.
struct Start {
    params: RunParams,
    params_source: String,
    corner: Corner,
}

/// A reader that counts what it hands over (the progress of a streamed replay, in bytes).
struct Counted<'a, R> {
    inner: R,
    bytes: &'a AtomicU64,
}

impl<R: std::io::Read> std::io::Read for Counted<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.bytes.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// The reading side of [`verify_streaming`].
struct Pass<'a> {
    plan: &'a ReplayPlan,
    contents: LogContents,
    uses: Vec<ChannelUse>,
    /// Until the first frame (which fixes the configuration).
    start_tx: Option<SyncSender<Start>>,
    batch_tx: Option<SyncSender<Ticks>>,
    spent_rx: Receiver<Ticks>,
    last_sent_t_us: Option<u64>,
    /// One pass cannot verify this log: the caller reads it whole.
    give_up: bool,
    /// The log's own parameters are bad.
    error: Option<HostError>,
    progress: Progress,
    bytes_read: &'a AtomicU64,
}

/// What the re-run thread of [`verify_streaming`] hands back: the verdict, the re-run's log,
/// where its parameters came from (None: the reading pass gave up before it started).
type Outcome = Option<(Verdict, Option<LogSink>, String)>;

/// The re-run thread of [`verify_streaming`]: steps the firmware on each batch of ticks as the
/// reading pass sends them, and hands each spent batch back for reuse.
fn rerun_batches(
    plan: &ReplayPlan,
    start_rx: &Receiver<Start>,
    batch_rx: &Receiver<Ticks>,
    spent_tx: &Sender<Ticks>,
) -> Result<Outcome, HostError> {
    let Ok(start) = start_rx.recv() else {
        return Ok(None);
    };
    let mut fw = Firmware::new(start.params.firmware_config(start.corner));
    let mut log = start_out_log(plan, &start.params, start.corner, None)?;
    let mut verdict = Verdict::new(start.corner);
    let mut state = firmware::protocol::WireState::Boot as u8;
    for batch in batch_rx.iter() {
        for (t_us, inbound, logged) in batch.iter() {
            let got = fw.step(t_us, inbound);
            log_tick(&mut log, start.corner, &mut state, t_us, inbound, &got);
            verdict.tick(plan.show, t_us, logged, &got);
        }
        let _ = spent_tx.send(batch);
    }
    Ok(Some((verdict, log, start.params_source)))
}

impl Pass<'_> {
    /// The reader reached the end of the file (or of what a crash left of it): the last ticks
    /// go to the re-run, which starts now if no frame started it (a log without frames still
    /// gets its empty re-run). A file the reader refuses (malformed, an unsupported
    /// compression), a message that is not what its channel carries, or a tick past the limits
    /// fails the replay, whatever was verified before it.
    fn end_of_file(
        &mut self,
        end: Result<crate::log::mcap_stream::ReadEnd, crate::log::mcap_stream::McapReadError>,
    ) {
        match end {
            Ok(end) => {
                self.contents.truncated = end.truncated;
                self.contents.chunks_skipped = end.chunks_skipped;
            }
            Err(e) => {
                self.error
                    .get_or_insert(bad_log(&self.plan.log, refused(&e)));
            }
        }
        if let Some(why) = self.contents.malformed.take() {
            self.error
                .get_or_insert(bad_log(&self.plan.log, format!("malformed log: {why}")));
        }
        if self.contents.ticks.full() {
            self.error.get_or_insert(too_many_frames(&self.plan.log));
        }
        if !self.give_up && self.error.is_none() {
            self.start();
            let rest = std::mem::take(&mut self.contents.ticks);
            self.send(rest, true);
        }
    }

    fn on_piece(&mut self, piece: crate::log::mcap_stream::Piece<'_, LogContents>) {
        match piece {
            crate::log::mcap_stream::Piece::Event(e) => self.on_event(e),
            crate::log::mcap_stream::Piece::Digest(c) => self.on_digest(c),
        }
    }

    /// A chunk a decompression thread read: the same as its messages one by one.
    fn on_digest(&mut self, mut c: LogContents) {
        if self.give_up || self.error.is_some() || self.contents.malformed.is_some() {
            return;
        }
        if let Some(why) = c.malformed.take() {
            self.contents.malformed = Some(why);
            return;
        }
        if c.params.is_some() {
            // Parameters after the first frame (of the log, or of this chunk).
            if self.start_tx.is_none() || c.params_after_frames {
                self.give_up = true;
                return;
            }
            self.contents.params = c.params;
        }
        if c.frames_in + c.frames_out > 0 && self.start_tx.is_some() {
            self.start();
            if self.give_up || self.error.is_some() {
                return;
            }
        }
        let m = &mut self.contents;
        m.messages += c.messages;
        m.last_publish_ns = match (m.last_publish_ns, c.last_publish_ns) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        m.last_log_time_us = m.last_log_time_us.max(c.last_log_time_us);
        m.frames_in += c.frames_in;
        m.frames_out += c.frames_out;
        m.ticks.append(&c.ticks);
        self.send_if_full();
        self.progress
            .update(self.bytes_read.load(Ordering::Relaxed) >> 20);
    }

    fn on_event(&mut self, e: Event<'_>) {
        if self.give_up || self.error.is_some() || self.contents.malformed.is_some() {
            return;
        }
        match e {
            Event::Channel { id, topic } => {
                let id = usize::from(id);
                if self.uses.len() <= id {
                    self.uses.resize(id + 1, ChannelUse::Other);
                }
                self.uses[id] = channel_use(topic);
            }
            Event::Message(m) => {
                let usage = self
                    .uses
                    .get(usize::from(m.channel_id))
                    .copied()
                    .unwrap_or(ChannelUse::Other);
                match usage {
                    // Parameters after the first frame: the frames before them would have been
                    // re-run with other ones.
                    ChannelUse::Params if self.start_tx.is_none() => {
                        self.give_up = true;
                        return;
                    }
                    ChannelUse::Frames(_) if self.start_tx.is_some() => {
                        self.start();
                        if self.give_up || self.error.is_some() {
                            return;
                        }
                    }
                    _ => {}
                }
                self.contents
                    .take_message(usage, m.log_time_ns, m.publish_time_ns, m.data);
                self.send_if_full();
                if self.contents.messages & CHECK_MASK == 0 {
                    self.progress
                        .update(self.bytes_read.load(Ordering::Relaxed) >> 20);
                }
            }
        }
    }

    /// Past [`BATCH_TICKS`], hands the whole ticks gathered so far to the re-run (the last tick
    /// may go on in the next message or chunk, so it stays).
    fn send_if_full(&mut self) {
        if self.contents.ticks.spans.len() > BATCH_TICKS {
            let fresh = self.spent_rx.try_recv().unwrap_or_default();
            let full = self.contents.ticks.split_last(fresh);
            self.send(full, false);
        }
    }

    /// Fixes the configuration and starts the re-run.
    fn start(&mut self) {
        let Some(tx) = self.start_tx.take() else {
            return;
        };
        let logged = self.contents.params.as_ref();
        match resolve_params(self.plan, logged) {
            Ok((params, params_source)) => {
                let start = Start {
                    params,
                    params_source,
                    corner: mcap_corner(self.plan.corner, logged),
                };
                // A re-run that is gone has failed: its error is what the join reports.
                if tx.send(start).is_err() {
                    self.give_up = true;
                }
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Hands a batch of whole ticks to the re-run (`last`: the log's last batch, whose last tick
    /// a truncated log has only in part).
    fn send(&mut self, mut batch: Ticks, last: bool) {
        let Some((first_t, last_t)) = batch.time_range() else {
            return;
        };
        // Ticks out of time order are sorted by the whole-log path.
        if batch.unsorted || self.last_sent_t_us.is_some_and(|t| first_t <= t) {
            self.give_up = true;
            return;
        }
        self.last_sent_t_us = Some(last_t);
        if last && self.contents.truncated.is_some() {
            batch.drop_last();
        }
        let sent = self
            .batch_tx
            .as_ref()
            .is_some_and(|tx| tx.send(batch).is_ok());
        if !sent {
            self.give_up = true;
        }
    }
}

/// `--verify` of an MCAP log in one pass: this thread reads and groups the log (with the
/// reader's decompression threads) and hands batches of [`BATCH_TICKS`] ticks to a re-run
/// thread as they fill, so reading and re-running overlap and the log is never held whole
/// (a few batches in flight, recycled).
///
/// The configuration is fixed at the log's first frame (a log `recd` writes carries
/// `/run/params` before it). `Ok(None)` where one pass cannot do and the caller reads the log
/// whole: ticks out of time order, or `/run/params` after a frame.
pub(super) fn verify_streaming(
    plan: &ReplayPlan,
    options: &ReplayOptions,
    started: Instant,
) -> Result<Option<ReplaySummary>, HostError> {
    let file = std::fs::File::open(&plan.log).map_err(|source| HostError::Io {
        path: plan.log.clone(),
        source,
    })?;
    let file_mib = file.metadata().map_or(0, |m| m.len() >> 20);
    let bytes_read = AtomicU64::new(0);
    // Small: chunk bodies are read past it, straight into their buffers.
    let src = std::io::BufReader::with_capacity(
        64 << 10,
        Counted {
            inner: file,
            bytes: &bytes_read,
        },
    );
    let skip = |topic: &str| {
        !matches!(
            channel_use(topic),
            ChannelUse::Frames(_) | ChannelUse::Params
        )
    };
    let (start_tx, start_rx) = sync_channel::<Start>(1);
    let (batch_tx, batch_rx) = sync_channel::<Ticks>(2);
    let (spent_tx, spent_rx) = channel::<Ticks>();
    std::thread::scope(|scope| {
        let rerun = scope.spawn(move || rerun_batches(plan, &start_rx, &batch_rx, &spent_tx));
        let mut pass = Pass {
            plan,
            contents: empty_mcap_contents(true),
            uses: Vec::new(),
            start_tx: Some(start_tx),
            batch_tx: Some(batch_tx),
            spent_rx,
            last_sent_t_us: None,
            give_up: false,
            error: None,
            progress: Progress::new(file_mib, "MiB", !options.progress),
            bytes_read: &bytes_read,
        };
        let end = crate::log::mcap_stream::read_digested_from(
            src,
            skip,
            |topic| channel_use(topic).class(),
            digest_chunk,
            |piece| pass.on_piece(piece),
        );
        let read_time_s = started.elapsed().as_secs_f64();
        pass.end_of_file(end);
        pass.progress.finish();
        // The re-run ends when its queues close.
        pass.start_tx = None;
        pass.batch_tx = None;
        let rerun = rerun.join().map_err(|_| HostError::Runtime {
            what: "the re-run thread panicked",
            source: None,
        })??;
        if let Some(e) = pass.error {
            return Err(e);
        }
        let (false, Some((verdict, log, params_source))) = (pass.give_up, rerun) else {
            return Ok(None);
        };
        let mut summary = new_summary(plan, &pass.contents, params_source);
        summary.verified = true;
        summary.streamed = true;
        summary.read_time_s = read_time_s;
        verdict.write_into(&mut summary);
        finish(summary, log, started).map(Some)
    })
}
