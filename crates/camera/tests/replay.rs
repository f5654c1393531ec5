//! Recording, replaying and fault injection: what the run loop's own tests build on.

use std::path::Path;
use std::time::{Duration, Instant};

use camera::replay::{
    Annotation, FolderSource, MemorySource, RecordError, Recorder, Recording, RecordingSource,
    open_replay,
};
use camera::testing::{Fault, FaultySource};
use camera::{FrameSource, GrayFrame, Pacing, Recovery, SourceError, StereoPair};

fn pair(seq: u64, ts_ms: u64, w: usize, h: usize) -> StereoPair {
    let l = GrayFrame::from_fn(w, h, |x, y| (x * 3 + y * 5 + seq as usize) as u8).unwrap();
    let r = GrayFrame::from_fn(w, h, |x, y| (x * 7 + y + 2 * seq as usize) as u8).unwrap();
    StereoPair::new(
        l,
        r,
        Duration::from_millis(ts_ms),
        Duration::from_micros(1500 + seq),
        seq,
    )
    .unwrap()
}

fn drain(src: &mut impl FrameSource) -> Vec<StereoPair> {
    let mut out = Vec::new();
    while let Some(p) = src.next_pair(Duration::from_secs(5)).unwrap() {
        out.push(p);
    }
    out
}

const T: Duration = Duration::from_secs(5);

#[test]
fn a_recording_replays_exactly_what_was_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let rec_dir = dir.path().join("run1");
    let mut rec =
        Recorder::create_with_columns(&rec_dir, "{\"fps\": 30}", &["nearest_disparity"]).unwrap();
    let pairs: Vec<StereoPair> = [(0, 0), (1, 33), (3, 100), (4, 133)]
        .iter()
        .map(|&(s, t)| pair(s, t, 31, 17))
        .collect();
    let notes = ["forward", "left, hard", "say \"stop\"", ""];
    for (i, p) in pairs.iter().enumerate() {
        let d = i.to_string();
        rec.record(
            p,
            &Annotation {
                decision: (!notes[i].is_empty()).then_some(notes[i]),
                byte: (i != 3).then_some(0x40 + i as u8),
                extra: &[&d],
            },
        )
        .unwrap();
    }
    assert_eq!(rec.rows(), 4);
    rec.finish().unwrap();

    let recording = Recording::open(&rec_dir).unwrap();
    assert_eq!(recording.settings(), Some("{\"fps\": 30}"));
    assert_eq!(recording.size(), (31, 17));
    let rows = recording.rows();
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[1].decision.as_deref(), Some("left, hard"));
    assert_eq!(rows[2].decision.as_deref(), Some("say \"stop\""));
    assert_eq!(rows[3].decision, None);
    assert_eq!(rows[2].byte, Some(0x42));
    assert_eq!(rows[3].byte, None);
    assert_eq!(
        rows[3].extra,
        vec![("nearest_disparity".to_string(), "3".to_string())]
    );
    let text = std::fs::read_to_string(rec_dir.join("frames.csv")).unwrap();
    assert!(
        text.starts_with(
            "sequence,timestamp_us,skew_us,left,right,decision,byte,nearest_disparity\n"
        ),
        "{text}"
    );
    assert!(
        text.contains("3,100000,1503,pairs/000003-left.png,pairs/000003-right.png,"),
        "{text}"
    );

    let mut src = recording.into_source(Pacing::Fastest);
    let replayed = drain(&mut src);
    assert_eq!(
        replayed, pairs,
        "pixels, times, skews and sequence numbers survive"
    );
    assert_eq!(src.stats().pairs, 4);
    assert!(src.next_pair(T).unwrap().is_none(), "stays ended");
}

#[test]
fn the_recorder_refuses_bad_input_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("old.txt"), "x").unwrap();
    assert!(matches!(
        Recorder::create(dir.path(), "{}"),
        Err(RecordError::NotEmpty(_))
    ));
    assert!(matches!(
        Recorder::create_with_columns(dir.path().join("a"), "{}", &["byte"]),
        Err(RecordError::BadColumn(_))
    ));
    let out = dir.path().join("b");
    let mut rec = Recorder::create_with_columns(&out, "{}", &["x"]).unwrap();
    let err = rec
        .record(&pair(0, 0, 4, 4), &Annotation::default())
        .unwrap_err();
    assert!(matches!(
        err,
        RecordError::WrongValueCount {
            expected: 1,
            actual: 0
        }
    ));
    rec.record(
        &pair(5, 0, 4, 4),
        &Annotation {
            extra: &["1"],
            ..Annotation::default()
        },
    )
    .unwrap();
    let err = rec
        .record(
            &pair(5, 10, 4, 4),
            &Annotation {
                extra: &["1"],
                ..Annotation::default()
            },
        )
        .unwrap_err();
    assert!(matches!(
        err,
        RecordError::OutOfOrder {
            sequence: 5,
            previous: 5
        }
    ));
    // Nothing of the refused rows reached the disk.
    let files: Vec<_> = std::fs::read_dir(out.join("pairs")).unwrap().collect();
    assert_eq!(files.len(), 2);
    assert_eq!(Recording::open(&out).unwrap().rows().len(), 1);
}

fn write_recording(dir: &Path, csv: &str) {
    std::fs::create_dir_all(dir.join("pairs")).unwrap();
    let frame = GrayFrame::filled(8, 6, 9).unwrap();
    let small = GrayFrame::filled(6, 6, 9).unwrap();
    for (name, f) in [("a.png", &frame), ("b.png", &frame), ("small.png", &small)] {
        image::GrayImage::from_raw(f.width() as u32, f.height() as u32, f.data().to_vec())
            .unwrap()
            .save(dir.join("pairs").join(name))
            .unwrap();
    }
    std::fs::write(dir.join("frames.csv"), csv).unwrap();
}

#[test]
fn broken_recordings_are_clear_errors() {
    let header = "sequence,timestamp_us,skew_us,left,right,decision,byte\n";
    let cases = [
        ("", "empty file"),
        ("seq,ts\n1,2\n", "header must start with"),
        (
            &format!("{header}0,0,0,pairs/a.png\n"),
            "line 2: 4 fields, the header has 7",
        ),
        (
            &format!("{header}x,0,0,pairs/a.png,pairs/b.png,,\n"),
            "sequence `x` is not a whole number",
        ),
        (
            &format!("{header}0,0,0,pairs/a.png,pairs/b.png,,300\n"),
            "byte `300`",
        ),
        (
            &format!("{header}1,0,0,pairs/a.png,pairs/b.png,,\n1,5,0,pairs/a.png,pairs/b.png,,\n"),
            "line 3: sequence 1 after 1",
        ),
        (
            &format!(
                "{header}1,50,0,pairs/a.png,pairs/b.png,,\n2,40,0,pairs/a.png,pairs/b.png,,\n"
            ),
            "goes back",
        ),
        (
            &format!("{header}0,0,0,../a.png,pairs/b.png,,\n"),
            "must be a path inside",
        ),
        (
            &format!("{header}0,0,0,pairs/a.png,pairs/missing.png,,\n"),
            "missing.png",
        ),
        (
            &format!("{header}0,0,0,pairs/a.png,pairs/small.png,,\n"),
            "is 6x6 but",
        ),
        (header, "no pairs recorded"),
        (
            &format!("{header}0,0,0,pairs/a.png,\"pairs/b.png\n"),
            "unterminated",
        ),
        // Quoted line breaks stay escaped in the one-line error.
        (
            &format!("{header}\"1\n2\",0,0,pairs/a.png,pairs/b.png,,\n"),
            "sequence `1\\n2` is not a whole number",
        ),
        (
            &format!("{header}0,0,0,pairs/a.png,\"pairs/\nb.png\",,\n"),
            "right `pairs/\\nb.png` must be a path inside",
        ),
        (
            &format!("{header}0,0,0,pairs/a.png,pairs/b.png,,\"0x\n1\"\n"),
            "byte `0x\\n1`",
        ),
        ("\"seq\nuence\",ts\n", "found seq\\nuence,ts"),
    ];
    for (i, (csv, expected)) in cases.iter().enumerate() {
        let dir = tempfile::tempdir().unwrap();
        write_recording(dir.path(), csv);
        let err = Recording::open(dir.path()).unwrap_err();
        assert!(
            err.to_string().contains(expected),
            "case {i}: `{err}` lacks `{expected}`"
        );
        assert!(!err.to_string().contains('\n'), "case {i}: `{err}`");
        assert_eq!(err.recovery(), Recovery::Fatal);
    }
    let dir = tempfile::tempdir().unwrap();
    write_recording(
        dir.path(),
        &format!("{header}0,0,0,pairs/a.png,pairs/b.png,,0x4c\n"),
    );
    let rec = Recording::open(dir.path()).unwrap();
    assert_eq!(rec.rows()[0].byte, Some(0x4c));
    assert!(Recording::open(dir.path().join("nope")).is_err());
}

fn write_folder(dir: &Path, left: &[(&str, usize)], right: &[(&str, usize)]) {
    for (side, files) in [("left", left), ("right", right)] {
        std::fs::create_dir_all(dir.join(side)).unwrap();
        for (name, w) in files {
            let v = name.as_bytes()[0];
            image::GrayImage::from_pixel(*w as u32, 5, image::Luma([v]))
                .save(dir.join(side).join(name))
                .unwrap();
        }
    }
}

#[test]
fn image_folders_pair_by_name_in_name_order() {
    let dir = tempfile::tempdir().unwrap();
    write_folder(
        dir.path(),
        &[("b.png", 7), ("a.png", 7), ("c.png", 7)],
        &[("c.png", 7), ("a.png", 7), ("b.png", 7)],
    );
    std::fs::write(dir.path().join("left").join("notes.txt"), "ignored").unwrap();
    // A colour image is converted to grey.
    image::RgbImage::from_pixel(7, 5, image::Rgb([100, 100, 100]))
        .save(dir.path().join("right").join("b.png"))
        .unwrap();
    let mut src = FolderSource::open(dir.path(), Pacing::Fastest).unwrap();
    assert_eq!(src.len(), 3);
    assert_eq!((src.info().width, src.info().height), (7, 5));
    let pairs = drain(&mut src);
    let firsts: Vec<u8> = pairs.iter().map(|p| p.left().data()[0]).collect();
    assert_eq!(firsts, b"abc");
    assert_eq!(pairs[1].right().data()[0], 100);
    assert_eq!(
        pairs.iter().map(StereoPair::sequence).collect::<Vec<_>>(),
        [0, 1, 2]
    );
    assert_eq!(
        pairs[2].timestamp(),
        Duration::from_secs_f64(1.0 / 30.0) * 2
    );

    // Autodetection picks the folder layout.
    let mut auto = open_replay(dir.path(), Pacing::Fastest).unwrap();
    assert_eq!(drain(&mut auto).len(), 3);
}

#[test]
fn mismatched_image_folders_are_clear_errors() {
    type Files<'a> = &'a [(&'a str, usize)];
    let cases: [(Files, Files, &str); 4] = [
        (
            &[("a.png", 7), ("b.png", 7)],
            &[("a.png", 7)],
            "left/ has 2 PNGs but right/ has 1",
        ),
        (
            &[("a.png", 7)],
            &[("z.png", 7)],
            "left/a.png has no right/a.png",
        ),
        (
            &[("a.png", 7), ("b.png", 7)],
            &[("a.png", 7), ("b.png", 8)],
            "is 8x5 but",
        ),
        (&[], &[], "hold no PNG files"),
    ];
    for (left, right, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        write_folder(dir.path(), left, right);
        let err = FolderSource::open(dir.path(), Pacing::Fastest).unwrap_err();
        assert!(
            err.to_string().contains(expected),
            "`{err}` lacks `{expected}`"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let Err(err) = open_replay(dir.path(), Pacing::Fastest) else {
        panic!("an empty folder opened as a replay");
    };
    assert!(err.to_string().contains("neither a recording"), "{err}");
    // A PNG that is not a PNG.
    write_folder(dir.path(), &[("a.png", 4)], &[("a.png", 4)]);
    std::fs::write(
        dir.path().join("right").join("a.png"),
        b"\x89PNG\r\n\x1a\ngarbage",
    )
    .unwrap();
    assert!(FolderSource::open(dir.path(), Pacing::Fastest).is_err());
}

#[test]
fn recorded_pacing_waits_out_the_recorded_gaps_and_times_out_early() {
    let pairs = vec![pair(0, 0, 4, 4), pair(1, 60, 4, 4), pair(2, 120, 4, 4)];
    let mut src = MemorySource::with_pacing(pairs, Pacing::Recorded);
    let start = Instant::now();
    assert!(src.next_pair(T).unwrap().is_some());
    // The next one is due 60 ms later: a 5 ms timeout must come back as a timeout.
    let err = src.next_pair(Duration::from_millis(5)).unwrap_err();
    assert!(matches!(err, SourceError::Timeout { .. }), "{err}");
    assert_eq!(err.recovery(), Recovery::Retry);
    assert_eq!(src.next_pair(T).unwrap().unwrap().sequence(), 1);
    assert_eq!(src.next_pair(T).unwrap().unwrap().sequence(), 2);
    // Lower bound only: two 60 ms gaps cannot take less than 120 ms.
    assert!(start.elapsed() >= Duration::from_millis(120));
    assert!(src.next_pair(T).unwrap().is_none());
}

#[test]
fn fixed_rate_pacing_ignores_recorded_times() {
    let pairs = vec![
        pair(0, 0, 4, 4),
        pair(1, 10_000, 4, 4),
        pair(2, 20_000, 4, 4),
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut rec = Recorder::create(dir.path().join("r"), "{}").unwrap();
    for p in &pairs {
        rec.record(p, &Annotation::default()).unwrap();
    }
    let mut src = RecordingSource::open(dir.path().join("r"), Pacing::Fps(100.0)).unwrap();
    assert_eq!(src.info().nominal_fps, Some(100.0));
    let start = Instant::now();
    assert_eq!(drain(&mut src).len(), 3);
    let took = start.elapsed();
    assert!(took >= Duration::from_millis(20), "{took:?}");
    // Generous: the recorded gaps were 10 s each.
    assert!(took < Duration::from_secs(5), "{took:?}");
    assert_eq!(src.last_row().unwrap().sequence, 2);
}

#[test]
fn a_stall_times_out_then_resumes_with_the_next_pair() {
    let pairs: Vec<_> = (0..4).map(|i| pair(i, i * 33, 4, 4)).collect();
    let mut src =
        FaultySource::new(MemorySource::new(pairs)).at(2, Fault::Stall(Duration::from_millis(120)));
    assert_eq!(src.next_pair(T).unwrap().unwrap().sequence(), 0);
    assert_eq!(src.next_pair(T).unwrap().unwrap().sequence(), 1);
    let start = Instant::now();
    let mut timeouts = 0;
    let third = loop {
        match src.next_pair(Duration::from_millis(50)) {
            Ok(Some(p)) => break p,
            Err(e) if e.recovery() == Recovery::Retry => timeouts += 1,
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(third.sequence(), 2);
    assert!(
        timeouts >= 2,
        "120 ms stall with 50 ms timeouts gave {timeouts} timeouts"
    );
    assert!(start.elapsed() >= Duration::from_millis(120));
    assert_eq!(src.next_pair(T).unwrap().unwrap().sequence(), 3);
    assert!(src.next_pair(T).unwrap().is_none());
}

#[test]
fn a_disconnect_needs_reopens_and_then_goes_on() {
    let pairs: Vec<_> = (0..3).map(|i| pair(i, i * 33, 4, 4)).collect();
    let mut src = FaultySource::new(MemorySource::new(pairs))
        .at(1, Fault::Disconnect { failed_reopens: 2 })
        .at(1, Fault::Corrupt);
    assert!(src.next_pair(T).unwrap().is_some());
    let err = src.next_pair(T).unwrap_err();
    assert_eq!(err.recovery(), Recovery::Reopen, "{err}");
    // Still lost until reopened.
    assert_eq!(src.next_pair(T).unwrap_err().recovery(), Recovery::Reopen);
    for _ in 0..2 {
        let e = src.reopen().unwrap_err();
        assert_eq!(e.recovery(), Recovery::Reopen, "not back yet: {e}");
    }
    src.reopen().unwrap();
    assert_eq!(src.reopen_attempts(), 3);
    // The second fault planned at the same point strikes next.
    let e = src.next_pair(T).unwrap_err();
    assert!(matches!(e, SourceError::Corrupt { .. }), "{e}");
    assert_eq!(e.recovery(), Recovery::Retry);
    assert_eq!(src.next_pair(T).unwrap().unwrap().sequence(), 1);
    assert_eq!(src.stats().reopens, 1);
    assert_eq!(src.stats().corrupt_frames, 1);
}

#[test]
fn end_and_fatal_faults() {
    let pairs: Vec<_> = (0..5).map(|i| pair(i, 0, 4, 4)).collect();
    let mut ended = FaultySource::new(MemorySource::new(pairs.clone())).at(2, Fault::End);
    assert_eq!(drain(&mut ended).len(), 2);
    assert!(ended.next_pair(T).unwrap().is_none());
    let mut fatal = FaultySource::new(MemorySource::new(pairs)).at(0, Fault::Fatal);
    for _ in 0..2 {
        assert_eq!(fatal.next_pair(T).unwrap_err().recovery(), Recovery::Fatal);
    }
    assert!(fatal.info().description.starts_with("faulty memory"));
}

#[test]
fn replays_cannot_be_reopened() {
    let mut src = MemorySource::new(vec![pair(0, 0, 4, 4)]);
    let err = src.reopen().unwrap_err();
    assert_eq!(err.recovery(), Recovery::Fatal);
    assert!(err.to_string().contains("cannot be reopened"), "{err}");
}
