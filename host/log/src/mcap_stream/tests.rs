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
/// fails its CRC; something else is not MCAP.
#[test]
fn the_fast_reader_stops_cleanly_on_bad_files() {
    let bytes = ten_chunks_of_ten();
    let count = |b: &[u8]| {
        let mut n = 0;
        let end = read_messages(b, |e| n += matches!(e, Event::Message(_)) as u32).expect("mcap");
        (n, end)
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
    let (n, end) = count(&bad);
    assert!(n < 100);
    assert!(end.is_some());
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
