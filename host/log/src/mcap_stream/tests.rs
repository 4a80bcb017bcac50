//! The writer against the `mcap` crate (an independent reader), and the streaming reader on
//! good, cut, damaged and foreign files.

use super::*;

/// A file written here is read back by the `mcap` crate (an independent implementation of
/// the spec): every message in order with its fields, the summary's statistics and chunk
/// indexes, and each chunk through its index (which checks the chunk CRC).
#[test]
fn the_mcap_crate_reads_back_what_was_written() {
    let mut w = McapStream::new(Vec::new(), "test", 4096).expect("new");
    let s = w
        .add_schema("t/A", "ros1msg", b"uint32 x\n")
        .expect("schema");
    let a = w.add_channel(s, "/a", "ros1").expect("channel");
    let b = w.add_channel(s, "/b", "ros1").expect("channel");
    let n = 2000u32;
    for k in 0..n {
        let ch = if k % 3 == 0 { b } else { a };
        w.message(ch, k, u64::from(k) * 1000 + 5, 7, |buf| {
            buf.extend_from_slice(&k.to_le_bytes())
        })
        .expect("message");
        if k == 777 {
            w.flush().expect("flush");
        }
    }
    let late = w.add_channel(s, "/late", "json").expect("channel");
    w.message(late, n, 1, 2, |buf| buf.extend_from_slice(b"{}"))
        .expect("message");
    assert!(matches!(
        w.message(9, 0, 0, 0, |_| {}),
        Err(McapWriteError::UnknownChannel(9))
    ));
    let bytes = w.finish().expect("finish");

    let mut k = 0u32;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if k < n {
            assert_eq!(m.sequence, k);
            assert_eq!(m.log_time, u64::from(k) * 1000 + 5);
            assert_eq!(m.publish_time, 7);
            assert_eq!(&m.data[..], &k.to_le_bytes());
            assert_eq!(
                m.channel.topic,
                if k.is_multiple_of(3) { "/b" } else { "/a" }
            );
            assert_eq!(m.channel.schema.as_ref().expect("schema").name, "t/A");
        } else {
            assert_eq!(m.channel.topic, "/late");
        }
        k += 1;
    }
    assert_eq!(k, n + 1);

    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("present");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, u64::from(n) + 1);
    assert_eq!(stats.channel_count, 3);
    assert_eq!(stats.schema_count, 1);
    assert_eq!(stats.channel_message_counts[&a], 1333);
    assert_eq!(stats.channel_message_counts[&b], 667);
    assert_eq!(stats.message_start_time, 1);
    assert_eq!(stats.message_end_time, u64::from(n - 1) * 1000 + 5);
    assert!(summary.chunk_indexes.len() > 5);
    let mut via_index = 0;
    for idx in &summary.chunk_indexes {
        for rec in summary.stream_chunk(&bytes, idx).expect("chunk") {
            rec.expect("record");
            via_index += 1;
        }
    }
    assert_eq!(via_index, n + 1);
}

/// 100 messages in ten chunks (a flush every ten, as the crash-safety flush does).
fn ten_chunks_of_ten() -> Vec<u8> {
    let mut w = McapStream::new(Vec::new(), "test", 1 << 20).expect("new");
    let s = w
        .add_schema("t/A", "ros1msg", b"uint32 x\n")
        .expect("schema");
    let a = w.add_channel(s, "/a", "ros1").expect("channel");
    for k in 0..100u32 {
        w.message(a, k, u64::from(k), 0, |b| {
            b.extend_from_slice(&k.to_le_bytes())
        })
        .expect("message");
        if k % 10 == 9 {
            w.flush().expect("flush");
        }
    }
    w.finish().expect("finish")
}

/// A file cut anywhere (a crash) still streams every message of its complete chunks: ours
/// (which checks each chunk's CRC, so hands over whole chunks only) and the `mcap` crate's
/// reader (which decodes a cut chunk as far as it goes: its first record is a block of its
/// own, see [`compress_chunk`]).
#[test]
fn a_truncated_file_streams_its_complete_chunks() {
    let bytes = ten_chunks_of_ten();
    let cut = &bytes[..bytes.len() / 2];
    let theirs = mcap::MessageStream::new(cut)
        .expect("stream")
        .take_while(Result::is_ok)
        .count();
    let mut ours = 0;
    let end =
        read_messages(cut, |e| ours += usize::from(matches!(e, Event::Message(_)))).expect("reads");
    assert!(end.is_some(), "a cut file says so");
    assert!((30..100).contains(&ours) && ours % 10 == 0, "{ours}");
    assert!(theirs >= ours && theirs < ours + 10, "{theirs} vs {ours}");
}

/// The fast reader against the `mcap` crate's writer (an independent implementation), zstd
/// and uncompressed chunks and unchunked: the same messages as the crate's own reader.
#[test]
fn the_fast_reader_reads_what_the_mcap_crate_writes() {
    for (compression, chunks) in [
        (Some(mcap::Compression::Zstd), true),
        (None, true),
        (None, false),
    ] {
        let mut w = mcap::WriteOptions::new()
            .compression(compression)
            .use_chunks(chunks)
            .chunk_size(Some(3000))
            .create(std::io::Cursor::new(Vec::new()))
            .expect("writer");
        let s = w
            .add_schema("t/A", "ros1msg", b"uint32 x\n")
            .expect("schema");
        let a = w
            .add_channel(s, "/a", "ros1", &BTreeMap::new())
            .expect("channel");
        for k in 0..500u32 {
            let h = mcap::records::MessageHeader {
                channel_id: a,
                sequence: k,
                log_time: u64::from(k) * 10,
                publish_time: u64::from(k) * 10 + 1,
            };
            w.write_to_known_channel(&h, &k.to_le_bytes())
                .expect("write");
        }
        w.finish().expect("finish");
        let bytes = w.into_inner().into_inner();
        let mut topics = Vec::new();
        let mut got = Vec::new();
        let end = read_messages(&bytes, |e| match e {
            Event::Channel { id, topic } => topics.push((id, topic.to_string())),
            Event::Message(m) => got.push((
                m.channel_id,
                m.log_time_ns,
                m.publish_time_ns,
                m.data.to_vec(),
            )),
        })
        .expect("reads");
        assert_eq!(end, None, "{compression:?} {chunks}");
        assert_eq!(topics[0], (a, "/a".to_string()));
        let theirs: Vec<_> = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .map(|m| {
                let m = m.expect("message");
                (m.channel.id, m.log_time, m.publish_time, m.data.to_vec())
            })
            .collect();
        assert_eq!(got.len(), 500);
        assert_eq!(got, theirs, "{compression:?} {chunks}");
    }
}

/// A cut file hands over its complete chunks and says where it stopped; a corrupted chunk
/// is an error (it was once reported as a cut file); something else is not MCAP.
#[test]
fn the_fast_reader_stops_cleanly_on_bad_files() {
    let bytes = ten_chunks_of_ten();
    let count_or = |b: &[u8]| {
        let mut n = 0;
        let end = read_messages(b, |e| n += matches!(e, Event::Message(_)) as u32);
        (n, end)
    };
    let count = |b: &[u8]| {
        let (n, end) = count_or(b);
        (n, end.expect("mcap"))
    };
    assert_eq!(count(&bytes), (100, None));
    for cut in [bytes.len() / 3, bytes.len() / 2] {
        let (n, end) = count(&bytes[..cut]);
        assert!(n % 10 == 0 && n < 100, "{n}");
        let why = end.expect("says why");
        assert!(why.contains("cut"), "{why}");
    }
    // Cut in the summary section: every message is there.
    assert_eq!(count(&bytes[..bytes.len() - 40]), (100, None));
    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x55;
    let (n, end) = count_or(&bad);
    assert!(n < 100 && n % 10 == 0, "{n}");
    let why = end.expect_err("a damaged chunk is an error").to_string();
    assert!(why.starts_with("the chunk at byte "), "{why}");
    assert_eq!(read_messages(b"hello", |_| {}), Err(McapReadError::NotMcap));
}

/// Bulk channels get chunks of their own, announced by the layout record: a reader that
/// skips them leaves those chunks undecoded and still gets every other message in order; a
/// reader that skips nothing (and the `mcap` crate) gets everything.
#[test]
fn bulk_channels_are_chunked_alone_and_skippable() {
    let mut w = McapStream::new(Vec::new(), "test", 2048).expect("new");
    let s = w
        .add_schema("t/A", "ros1msg", b"uint32 x\n")
        .expect("schema");
    let frames = w.add_channel(s, "/can", "ros1").expect("channel");
    let plant = w.add_bulk_channel(s, "/plant", "ros1").expect("channel");
    for k in 0..3000u32 {
        let t = u64::from(k / 3);
        let ch = if k % 3 == 2 { plant } else { frames };
        w.message(ch, k, t, 0, |b| b.extend_from_slice(&[0xAB; 40]))
            .expect("message");
        if k % 700 == 699 {
            w.flush().expect("flush");
        }
    }
    let bytes = w.finish().expect("finish");
    let read = |skip_plant: bool| {
        let mut got = Vec::new();
        let end = read_messages_from(
            &bytes[..],
            |t| skip_plant && t == "/plant",
            |e| {
                if let Event::Message(m) = e {
                    got.push((m.channel_id, m.log_time_ns));
                }
            },
        )
        .expect("reads");
        (got, end)
    };
    let (all, end) = read(false);
    assert_eq!(
        (all.len(), end.chunks_skipped, end.truncated),
        (3000, 0, None)
    );
    let (some, end) = read(true);
    assert!(end.chunks_skipped > 10, "{end:?}");
    assert_eq!(end.truncated, None);
    assert_eq!(some.len(), 2000);
    assert!(some.iter().all(|(c, _)| *c == frames));
    assert!(
        some.windows(2).all(|w| w[0].1 <= w[1].1),
        "frames stay in order"
    );
    // The crate reads all of it, the layout record included.
    assert_eq!(
        mcap::MessageStream::new(&bytes).expect("mcap").count(),
        3000
    );
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("present");
    assert_eq!(summary.stats.expect("stats").metadata_count, 1);
    assert_eq!(summary.metadata_indexes[0].name, LAYOUT_NAME);
}

/// A test digest: the log times of a chunk's messages, all on channel class 1 (`/a`); `None`
/// (hand the records over) for any other record, or for a chunk holding log time `refuse`.
fn log_times_of_a(classes: &Classes, records: &[u8], refuse: Option<u64>) -> Option<Vec<u64>> {
    chunk_messages(records)
        .map(|m| {
            let m = m.ok()?;
            (classes.get(usize::from(m.channel_id)) == Some(&1) && Some(m.log_time_ns) != refuse)
                .then_some(m.log_time_ns)
        })
        .collect()
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

    /// Bad input never panics: a valid file with bytes overwritten anywhere, or cut
    /// anywhere, reads to an end (complete or with a reason), and whatever is handed over
    /// before the damage is what was written.
    #[test]
    fn damaged_files_never_panic(
        edits in proptest::collection::vec((0usize..4000, proptest::num::u8::ANY), 1..8),
        cut in 0usize..4000,
    ) {
        let good = ten_chunks_of_ten();
        let mut bad = good.clone();
        for (at, byte) in &edits {
            let at = at % bad.len();
            bad[at] = *byte;
        }
        bad.truncate(cut.max(8).min(bad.len()));
        let mut seen = Vec::new();
        let end = read_messages(&bad, |e| {
            if let Event::Message(m) = e {
                seen.push(m.log_time_ns);
            }
        });
        if let Ok(None) = end {
            // Read to the end without complaint: then no damage reached a message.
            proptest::prop_assert!(seen.iter().all(|t| *t < 100));
        }
        // The digesting reader: the same messages, whether the workers take a chunk
        // (log times collected there) or hand its records over.
        let mut digested = Vec::new();
        let digest_end = read_digested_from(
            &bad[..],
            |_| false,
            |topic| u8::from(topic == "/a"),
            |classes, records| log_times_of_a(classes, records, None),
            |piece| match piece {
                Piece::Digest(times) => digested.extend(times),
                Piece::Event(Event::Message(m)) => digested.push(m.log_time_ns),
                Piece::Event(_) => {}
            },
        );
        proptest::prop_assert_eq!(&digest_end.map(|e| e.truncated), &end);
        proptest::prop_assert_eq!(&digested, &seen);
    }
}

/// A chunk whose frame decodes to more than it declares is refused the same way by both
/// readers, whatever the buffer held before (proptest's case: the byte at 792 set to 58, the
/// file cut at 3251; the streaming reader's buffer kept the capacity of an earlier chunk and
/// took the extra bytes, the digesting reader's did not).
#[test]
fn a_chunk_longer_than_declared_is_refused_alike_by_both_readers() {
    let mut bad = ten_chunks_of_ten();
    bad[792] = 58;
    bad.truncate(3251);
    let end = read_messages(&bad, |_| {});
    let digest_end = read_digested_from(
        &bad[..],
        |_| false,
        |topic| u8::from(topic == "/a"),
        |classes, records| log_times_of_a(classes, records, None),
        |_| {},
    );
    assert_eq!(digest_end.map(|e| e.truncated), end);
    let Err(McapReadError::Malformed(why)) = end else {
        panic!("not refused: {end:?}")
    };
    assert!(why.contains("does not decompress to the"), "{why}");
}

/// The workers digest every chunk of a file whose channels they know, and hand over the
/// records of one whose channel they do not.
#[test]
fn digests_come_in_file_order() {
    let bytes = ten_chunks_of_ten();
    let mut pieces = Vec::new();
    let end = read_digested_from(
        &bytes[..],
        |_| false,
        |topic| u8::from(topic == "/a"),
        |classes, records| log_times_of_a(classes, records, Some(55)),
        |piece| match piece {
            Piece::Digest(times) => pieces.push((true, times)),
            Piece::Event(Event::Message(m)) => pieces.push((false, vec![m.log_time_ns])),
            Piece::Event(_) => {}
        },
    )
    .expect("reads");
    assert_eq!(end.truncated, None);
    let all: Vec<u64> = pieces.iter().flat_map(|(_, t)| t.clone()).collect();
    assert_eq!(all, (0..100).collect::<Vec<u64>>());
    // Nine chunks digested; the one with message 55 handed over message by message.
    assert_eq!(pieces.iter().filter(|(d, _)| *d).count(), 9);
    assert_eq!(pieces.iter().filter(|(d, _)| !*d).count(), 10);
}

/// A file made by hand, for what [`McapStream`] never writes: the magic, a Header, a Channel
/// (id 1, `/a`), the records `body` writes, DataEnd, an empty summary, the Footer.
fn hand_made(body: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    write::record(&mut b, OP_HEADER, |b| {
        write::put_str(b, "");
        write::put_str(b, "hostile");
    });
    write::record(&mut b, OP_CHANNEL, |b| {
        b.extend_from_slice(&1u16.to_le_bytes());
        b.extend_from_slice(&0u16.to_le_bytes());
        write::put_str(b, "/a");
        write::put_str(b, "ros1");
        b.extend_from_slice(&0u32.to_le_bytes());
    });
    body(&mut b);
    write::record(&mut b, OP_DATA_END, |b| {
        b.extend_from_slice(&0u32.to_le_bytes())
    });
    write::record(&mut b, OP_FOOTER, |b| b.extend_from_slice(&[0; 20]));
    b.extend_from_slice(MAGIC);
    b
}

/// A Message record on channel 1 at `t` ns.
fn message_record(b: &mut Vec<u8>, t: u64, data: &[u8]) {
    write::record(b, OP_MESSAGE, |b| {
        b.extend_from_slice(&1u16.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes());
        b.extend_from_slice(&t.to_le_bytes());
        b.extend_from_slice(&t.to_le_bytes());
        b.extend_from_slice(data);
    });
}

/// A Chunk record declaring `size` bytes of records and `crc`, holding `data` compressed with
/// `compression`.
fn chunk_record(b: &mut Vec<u8>, size: u64, crc: u32, compression: &str, data: &[u8]) {
    write::record(b, OP_CHUNK, |b| {
        b.extend_from_slice(&0u64.to_le_bytes());
        b.extend_from_slice(&0u64.to_le_bytes());
        b.extend_from_slice(&size.to_le_bytes());
        b.extend_from_slice(&crc.to_le_bytes());
        write::put_str(b, compression);
        b.extend_from_slice(&(data.len() as u64).to_le_bytes());
        b.extend_from_slice(data);
    });
}

/// `n` bytes of zeros as one zstd frame, compressed a MiB at a time (a few bytes per 128 KiB
/// block: 1 GiB of zeros is about 32 kB).
fn zstd_zeros(n: u64) -> Vec<u8> {
    use std::io::Write as _;
    let mut e = zstd::stream::write::Encoder::new(Vec::new(), 1).expect("encoder");
    let mib = vec![0u8; 1 << 20];
    let mut left = n;
    while left > 0 {
        let k = left.min(mib.len() as u64) as usize;
        e.write_all(&mib[..k]).expect("compress");
        left -= k as u64;
    }
    e.finish().expect("finish")
}

/// What a hand-made file reads to: the messages handed over, and how it ended.
fn read_all(bytes: &[u8]) -> (usize, Result<Option<String>, McapReadError>) {
    let mut n = 0;
    let end = read_messages(bytes, |e| n += usize::from(matches!(e, Event::Message(_))));
    (n, end)
}

/// The hand-made files are MCAP as far as the `mcap` crate is concerned: the good one reads
/// the same there and here, so the hostile ones below differ from it only in what they test.
#[test]
fn a_hand_made_file_is_mcap() {
    let bytes = hand_made(|b| {
        message_record(b, 5, &[1, 2, 3]);
        let mut records = Vec::new();
        message_record(&mut records, 6, &[4]);
        message_record(&mut records, 7, &[5]);
        chunk_record(
            b,
            records.len() as u64,
            crc32fast::hash(&records),
            "",
            &records,
        );
    });
    assert_eq!(read_all(&bytes), (3, Ok(None)));
    let theirs = mcap::MessageStream::new(&bytes).expect("mcap");
    assert_eq!(
        theirs
            .map(|m| m.expect("message").log_time)
            .collect::<Vec<_>>(),
        [5, 6, 7]
    );
}

/// Record lengths from a hostile file: a held record (Chunk, Message, Channel) claiming more
/// than the limit is an error at once, whatever the file holds (no allocation, no read to the
/// end); a record the reader skips (an Attachment, an unknown opcode) is read past, never held,
/// and one claiming more than the file has is a cut file.
#[test]
fn huge_record_lengths_are_refused_or_read_past() {
    for op in [OP_CHUNK, OP_MESSAGE, OP_CHANNEL] {
        for len in [MAX_RECORD_BYTES + 1, 1 << 40, 1 << 63, u64::MAX] {
            let bytes = hand_made(|b| {
                message_record(b, 1, &[]);
                b.push(op);
                b.extend_from_slice(&len.to_le_bytes());
                b.extend_from_slice(&[0; 64]);
            });
            let (n, end) = read_all(&bytes);
            assert_eq!(n, 1, "what came before is handed over");
            let why = end.expect_err("refused").to_string();
            assert!(
                why.contains(&format!("claims {len} bytes, more than the")),
                "{why}"
            );
        }
    }
    // Skipped records: an Attachment of 2^63 bytes, an unknown opcode of u64::MAX: read past
    // to the end of the file, which is then cut.
    for (op, len) in [(0x09u8, 1u64 << 63), (0x7F, u64::MAX)] {
        let bytes = hand_made(|b| {
            message_record(b, 1, &[]);
            b.push(op);
            b.extend_from_slice(&len.to_le_bytes());
        });
        let (n, end) = read_all(&bytes);
        let cut = end.expect("a cut file").expect("says where");
        assert!(n == 1 && cut.contains("cut inside a record"), "{n} {cut}");
    }
    // A skipped record of a sane length is read past: the messages after it arrive.
    let bytes = hand_made(|b| {
        write::record(b, 0x09, |b| b.extend_from_slice(&[7; 100_000]));
        message_record(b, 2, &[]);
    });
    assert_eq!(read_all(&bytes), (1, Ok(None)));
}

/// Decompression bombs: a zstd chunk of 1 GiB of zeros (a few kB in the file). Declared as
/// what it is, it is more than a chunk may hold; declared as a small chunk, its decompression
/// stops at the declared size. Either way an error naming the chunk, in no more memory than
/// the declared size. (An earlier reader refused them by a ratio and called the file cut.)
#[test]
fn decompression_bombs_stop_at_the_declared_size() {
    let gib = 1u64 << 30;
    let bomb = zstd_zeros(gib);
    assert!(bomb.len() < 100_000, "{} bytes", bomb.len());
    for (declared, why) in [
        (
            gib,
            format!("declares {gib} bytes of records, more than the {MAX_CHUNK_BYTES}"),
        ),
        (
            1 << 20,
            "does not decompress to the 1048576 bytes it declares".to_string(),
        ),
        (
            MAX_CHUNK_BYTES,
            format!("does not decompress to the {MAX_CHUNK_BYTES} bytes it declares"),
        ),
        (
            0,
            "does not decompress to the 0 bytes it declares".to_string(),
        ),
    ] {
        let bytes = hand_made(|b| chunk_record(b, declared, 0, "zstd", &bomb));
        let (n, end) = read_all(&bytes);
        let e = end.expect_err("a bomb is refused").to_string();
        assert!(
            n == 0 && e.contains("the chunk at byte") && e.contains(&why),
            "{e}"
        );
    }
    // A chunk of exactly the limit is read (its records, of opcode 0, skipped): empty ones,
    // and one of a byte to end at the limit.
    let mut records = vec![0u8; MAX_CHUNK_BYTES as usize];
    records[MAX_CHUNK_BYTES as usize - 9] = 1;
    let full = zstd::bulk::compress(&records, 1).expect("compress");
    let bytes = hand_made(|b| chunk_record(b, MAX_CHUNK_BYTES, 0, "zstd", &full));
    assert_eq!(read_all(&bytes), (0, Ok(None)));
    // An uncompressed chunk whose size does not match what it holds.
    let bytes = hand_made(|b| chunk_record(b, 1 << 20, 0, "", &[0; 18]));
    let e = read_all(&bytes).1.expect_err("refused").to_string();
    assert!(
        e.contains("declares 1048576 bytes of records but holds 18"),
        "{e}"
    );
}

/// A compression the reader does not do is an error naming it (escaped, cut to 40
/// characters), not a file cut short and not a fallback that cannot read it either.
#[test]
fn unknown_compressions_are_named() {
    for (compression, shown) in [
        ("lz4", "\"lz4\""),
        ("bzip2\n\u{1b}[31m", "\"bzip2\\n\\u{1b}[31m\""),
    ] {
        let bytes = hand_made(|b| chunk_record(b, 4, 0, compression, &[1, 2, 3, 4]));
        assert_eq!(
            read_all(&bytes),
            (0, Err(McapReadError::Unsupported(shown.to_string())))
        );
    }
    let long = "x".repeat(100_000);
    let bytes = hand_made(|b| chunk_record(b, 4, 0, &long, &[1, 2, 3, 4]));
    let e = read_all(&bytes).1.expect_err("refused").to_string();
    assert!(
        e.len() < 200 && e.contains("…") && e.contains("not supported"),
        "{e}"
    );
}

/// Records too short for their fields, and records cut inside a chunk (whose length the chunk
/// vouches for): errors naming the chunk and the offset. They were handed over silently or
/// reported as a cut file.
#[test]
fn truncated_and_short_records_are_malformed() {
    // A Message of 10 bytes outside chunks, then one inside a chunk.
    let bytes = hand_made(|b| write::record(b, OP_MESSAGE, |b| b.extend_from_slice(&[0; 10])));
    let e = read_all(&bytes).1.expect_err("short").to_string();
    assert!(
        e.contains("a Message record of 10 bytes, shorter than its 22-byte header"),
        "{e}"
    );
    let mut short = Vec::new();
    message_record(&mut short, 1, &[]);
    write::record(&mut short, OP_MESSAGE, |b| b.extend_from_slice(&[0; 21]));
    let bytes = hand_made(|b| chunk_record(b, short.len() as u64, 0, "", &short));
    let (n, end) = read_all(&bytes);
    let e = end.expect_err("short").to_string();
    assert!(
        n == 1 && e.contains("its record at offset 31: a Message record of 21"),
        "{e}"
    );
    // A record inside a chunk claiming more than the chunk has.
    let mut cut = Vec::new();
    message_record(&mut cut, 1, &[]);
    cut.push(OP_MESSAGE);
    cut.extend_from_slice(&(1u64 << 62).to_le_bytes());
    let bytes = hand_made(|b| chunk_record(b, cut.len() as u64, 0, "", &cut));
    let e = read_all(&bytes).1.expect_err("cut").to_string();
    assert!(
        e.contains("its record at offset 31: the file is cut inside a record"),
        "{e}"
    );
    // A Channel record without a UTF-8 topic.
    let bytes = hand_made(|b| {
        write::record(b, OP_CHANNEL, |b| {
            b.extend_from_slice(&[2, 0, 0, 0, 2, 0, 0, 0, 0xFF, 0xFE]);
        })
    });
    let e = read_all(&bytes).1.expect_err("bad channel").to_string();
    assert!(
        e.contains("a Channel record of 10 bytes without its id and a UTF-8 topic"),
        "{e}"
    );
    // The file cut inside a Message record outside chunks: a crash, not an error.
    let mut bytes = hand_made(|b| message_record(b, 1, &[0; 100]));
    let at = bytes
        .iter()
        .rposition(|b| *b == OP_MESSAGE)
        .expect("message");
    bytes.truncate(at + 50);
    let (n, end) = read_all(&bytes);
    assert!(
        n == 0
            && end
                .expect("cut")
                .expect("says")
                .contains("cut inside a record")
    );
}

/// The reader never reads the summary section: an index pointing outside the file (or
/// anywhere) changes nothing, and the messages are those of the data section.
#[test]
fn indexes_pointing_outside_the_file_are_never_followed() {
    let good = ten_chunks_of_ten();
    let mut bad = good.clone();
    // The Footer's summary start and summary offset start, then every Chunk Index's chunk
    // offset: u64::MAX.
    let footer = bad.len() - 8 - 29;
    assert_eq!(bad[footer], OP_FOOTER);
    bad[footer + 9..footer + 25].fill(0xFF);
    let mut at = 8;
    let mut indexes = 0;
    while let Ok(Some((op, _, next))) = next_record(&bad, at) {
        if op == OP_CHUNK_INDEX {
            bad[at + 9 + 16..at + 9 + 24].fill(0xFF);
            indexes += 1;
        }
        at = next;
    }
    assert_eq!(indexes, 10);
    assert_eq!(read_all(&bad), read_all(&good));
    assert_eq!(read_all(&good), (100, Ok(None)));
}

/// Many tiny chunks (one message each, 50,000 of them): every message in order, the buffers
/// recycled (no growth per chunk).
#[test]
fn many_tiny_chunks_read_in_order() {
    let n = 50_000u64;
    let bytes = hand_made(|b| {
        for t in 0..n {
            let mut r = Vec::new();
            message_record(&mut r, t, &t.to_le_bytes());
            chunk_record(b, r.len() as u64, crc32fast::hash(&r), "", &r);
        }
    });
    let mut times = Vec::new();
    let end = read_messages(&bytes, |e| {
        if let Event::Message(m) = e {
            times.push(m.log_time_ns);
        }
    });
    assert_eq!(end, Ok(None));
    assert_eq!(times, (0..n).collect::<Vec<_>>());
}
