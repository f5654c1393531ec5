//! Sinks without hardware, and refusing bad input before anything is written.

use motor::{
    Command, DryRunSink, Error, MotorSink, NibbleOrder, RecordingSink, SerialConfig, SerialSink,
    Wheel, send_speeds,
};

#[test]
fn refused_speeds_write_nothing() {
    let mut wire = RecordingSink::new();
    for (l, r) in [(8, 0), (0, 8), (-9, 0), (0, -9), (100, -100), (i32::MIN, 0)] {
        let err = send_speeds(&mut wire, l, r, NibbleOrder::LeftRight).unwrap_err();
        assert!(matches!(err, Error::Speed(_)), "{err}");
        assert!(wire.is_empty(), "({l}, {r}) wrote {:?}", wire.bytes());
    }
    let Error::Speed(e) = send_speeds(&mut wire, 3, 9, NibbleOrder::LeftRight).unwrap_err() else {
        unreachable!()
    };
    assert_eq!((e.wheel, e.value), (Some(Wheel::Right), 9));
    assert!(wire.is_empty());
    // The edges are accepted.
    assert_eq!(
        send_speeds(&mut wire, 7, -8, NibbleOrder::LeftRight).unwrap(),
        0x78
    );
    assert_eq!(
        send_speeds(&mut wire, 7, -8, NibbleOrder::RightLeft).unwrap(),
        0x87
    );
    assert_eq!(wire.bytes(), [0x78, 0x87]);
}

#[test]
fn dry_run_prints_one_line_per_byte() {
    let mut sink = DryRunSink::new(Vec::new(), NibbleOrder::LeftRight);
    sink.send(Command::new(7, -1).unwrap().encode(NibbleOrder::LeftRight))
        .unwrap();
    sink.send(0x00).unwrap();
    sink.send(0x88).unwrap();
    let text = String::from_utf8(sink.into_inner()).unwrap();
    assert_eq!(
        text,
        "0x7f left +7 right -1\n0x00 left +0 right +0\n0x88 left -8 right -8\n"
    );
    let mut sink = DryRunSink::new(Vec::new(), NibbleOrder::RightLeft);
    sink.send(0x7f).unwrap();
    assert_eq!(
        String::from_utf8(sink.into_inner()).unwrap(),
        "0x7f left -1 right +7\n"
    );
}

#[test]
fn recording_sink_clones_share_the_bytes() {
    let a = RecordingSink::new();
    let mut b = a.clone();
    b.send(1).unwrap();
    b.send(2).unwrap();
    assert_eq!(a.bytes(), [1, 2]);
    assert_eq!(a.len(), 2);
    a.clear();
    assert!(b.is_empty());
}

#[test]
fn a_port_that_cannot_be_opened_says_which_and_why() {
    let err =
        SerialSink::open("/dev/stereopilot-no-such-port", &SerialConfig::default()).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, Error::Open { baud: 9600, .. }), "{msg}");
    assert!(
        msg.starts_with("cannot open serial port /dev/stereopilot-no-such-port at 9600 baud: "),
        "{msg}"
    );
    let err = SerialSink::open("/dev/null", &SerialConfig::with_baud(0)).unwrap_err();
    assert!(matches!(err, Error::Baud { baud: 0 }), "{err}");
}

#[test]
fn open_sink_picks_dry_run_by_name() {
    // `dry-run` never touches a device; anything else is a serial port.
    let mut s = motor::open_sink(
        motor::DRY_RUN_PORT,
        &SerialConfig::default(),
        NibbleOrder::LeftRight,
    )
    .unwrap();
    s.send(0x00).unwrap();
    assert!(matches!(
        motor::open_sink(
            "/dev/stereopilot-no-such-port",
            &SerialConfig::default(),
            NibbleOrder::LeftRight
        ),
        Err(Error::Open { .. })
    ));
}
