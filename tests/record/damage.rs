//! Damaged files: a recording cut short at several places, and one with a byte flipped
//! inside a chunk. The official streaming reader reads up to the damage; `recover` writes a
//! whole file of everything valid that both independent readers accept, and a truncation
//! never costs more than the chunk it falls in.

use std::time::Duration;

use granlab::record::{self, InstrumentInfo, Loss, RecordOptions, Recorder, RunInfo};

use super::{check_rejects, check_stream, check_whole, count, TempDir};

/// 1200 samples at 1 kHz in four chunks of 300 (explicit flushes only).
fn write(path: &std::path::Path, compression: bool) {
    let mut options = RecordOptions::new(path);
    options.flush_every = Duration::ZERO;
    options.compression = compression;
    let instruments = [InstrumentInfo {
        name: "shaker".into(),
        channels: vec![
            ("time".into(), "s".into()),
            ("acceleration".into(), "g".into()),
        ],
        rate: 1000.0,
    }];
    let rec = Recorder::create(options, RunInfo::default(), &instruments).unwrap();
    for k in 0..1200u64 {
        let t = k as f64 / 1000.0;
        rec.sample(0, k, t, &[t, (t * 120.0).sin()]);
        if k % 300 == 299 {
            rec.flush();
        }
    }
    rec.finish().unwrap();
}

#[test]
fn a_cut_recording_is_read_to_its_last_whole_chunk_and_recovered() {
    let dir = TempDir::new("cut");
    let path = dir.file("whole.mcap");
    write(&path, true);
    let bytes = std::fs::read(&path).unwrap();
    let info = record::info(&path).unwrap();
    assert_eq!(info.chunks, 4);
    let (cut_path, out) = (dir.file("cut.mcap"), dir.file("recovered.mcap"));
    for fraction in [0.3, 0.6, 0.9, 0.99] {
        let cut = (bytes.len() as f64 * fraction) as usize;
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let (_, walk) = check_rejects(&cut_path);
        if let Some(why) = walk {
            assert!(why.contains("no end magic"), "{why}");
        }
        let report = record::recover(&cut_path, &out).unwrap();
        let kept = report.messages["/shaker/telemetry"];
        assert_eq!(kept % 300, 0, "whole chunks only: {report}");
        assert!(report.lost.contains(&Loss::NoFooter), "{report}");
        if let Some(v) = check_stream(&cut_path) {
            assert_eq!(
                count(&v, "message_count"),
                kept,
                "streaming read of a {cut}-byte cut"
            );
        }
        let (check, walk) = check_whole(&out);
        for v in [check, walk].into_iter().flatten() {
            assert_eq!(count(&v, "message_count"), kept, "{v}");
        }
    }
}

#[test]
fn a_flipped_byte_costs_its_chunk_only() {
    let dir = TempDir::new("flip");
    let path = dir.file("whole.mcap");
    write(&path, true);
    let mut bytes = std::fs::read(&path).unwrap();
    // A byte in the middle of the third chunk's compressed records.
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[2];
    let mid = (chunk.chunk_start_offset + chunk.chunk_length / 2) as usize;
    bytes[mid] ^= 0x55;
    let damaged = dir.file("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let (check, walk) = check_rejects(&damaged);
    if let Some(why) = walk {
        assert!(why.contains("Chunk"), "{why}");
    }
    if let Some(why) = check {
        assert!(
            why.to_lowercase().contains("crc") || why.contains("zstd") || why.contains("ecompress"),
            "{why}"
        );
    }
    let report = record::recover(&damaged, dir.file("recovered.mcap")).unwrap();
    assert!(
        matches!(report.lost[..], [Loss::BadChunk { .. }]),
        "exactly one chunk lost: {report}"
    );
    assert_eq!(report.messages["/shaker/telemetry"], 900, "{report}");
    if let Some(v) = check_stream(&damaged) {
        assert_eq!(v["ok"], false, "the streaming reader sees the damage: {v}");
    }
    let (check, walk) = check_whole(&dir.file("recovered.mcap"));
    for v in [check, walk].into_iter().flatten() {
        assert_eq!(count(&v, "message_count"), 900, "{v}");
    }
}

#[test]
fn an_uncompressed_recording_passes_both_readers() {
    let dir = TempDir::new("plain");
    let path = dir.file("plain.mcap");
    write(&path, false);
    let (check, walk) = check_whole(&path);
    if let Some(walk) = &walk {
        assert_eq!(walk["compression"], serde_json::json!([""]), "{walk}");
        assert_eq!(count(walk, "chunks_decompressed"), 4);
    }
    for v in [check, walk].into_iter().flatten() {
        assert_eq!(count(&v, "message_count"), 1200, "{v}");
    }
}
