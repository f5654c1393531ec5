//! What publishing a 320x240 disparity costs, on the loop's thread (the copy and the
//! hand-off) and on the publishing thread (NaN conversion, serialising, writing), with a
//! peer in the same domain subscribed so that every frame really goes out.
//!
//! `cargo run --release -p stereopilot-ros2 --example publish_cost [FRAMES] [FPS]`
//! (default 150 frames at 15 fps, the camera's rate).

use std::time::{Duration, Instant};

use avoid::{Decision, Outcome, Reason, Speeds};
use camera::{GrayFrame, StereoPair};
use pilot::{FrameReport, Sent, Tap};
use stereo::DisparityMap;
use stereopilot_ros2::{Peer, Ros2Tap, Settings};

/// This thread's CPU time: what `frame` costs the loop apart from the scheduler's
/// preemptions (on a loaded machine the wall clock counts other processes' time too).
fn thread_cpu() -> Duration {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to write into.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let frames: u64 = args.next().map_or(150, |a| a.parse().expect("FRAMES"));
    let fps: f64 = args.next().map_or(15.0, |a| a.parse().expect("FPS"));
    let (w, h) = (320, 240);
    let settings = Settings {
        domain: 77,
        namespace: format!("/cost_{}", std::process::id()),
        ..Default::default()
    };
    let mut tap = Ros2Tap::start(&settings, None).expect("the node starts");
    let peer = Peer::join(&settings).expect("the peer joins");
    let l = GrayFrame::from_fn(w, h, |x, y| (x + y) as u8).unwrap();
    let pair = StereoPair::new(l.clone(), l, Duration::ZERO, Duration::ZERO, 0).unwrap();
    let map = DisparityMap::from_vec(
        w,
        h,
        (0..w * h)
            .map(|i| {
                if i % 5 == 0 {
                    stereo::INVALID
                } else {
                    (i % 64) as f32
                }
            })
            .collect(),
    )
    .unwrap();
    let decider = avoid::DecisionParams::default().build().unwrap();
    let outcome = Outcome {
        decision: Decision::Forward,
        speeds: Speeds { left: 5, right: 5 },
        reason: Reason::Clear,
        regions: Vec::new(),
    };
    let report = |sent| FrameReport {
        pair: &pair,
        left: pair.left(),
        right: pair.right(),
        map: &map,
        max_disp: 64.0,
        decider: &decider,
        outcome: &outcome,
        remembered: None,
        memory: None,
        sent,
        byte: 0x55,
        label: "forward",
        match_ms: 0.0,
        latency_ms: 0.0,
        now: Duration::ZERO,
    };
    // Until the peer has matched (discovery), frames would go nowhere.
    let waited = Instant::now();
    loop {
        tap.frame(&report(Sent::auto(&outcome))).unwrap();
        if matches!(peer.disparity.take(), Ok(Some(_))) {
            break;
        }
        assert!(
            waited.elapsed() < Duration::from_secs(30),
            "the peer got nothing in 30 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let before = *tap.meter().lock().unwrap();
    let period = Duration::from_secs_f64(1.0 / fps);
    let mut received = 0u64;
    let mut cpu = Duration::ZERO;
    let began = Instant::now();
    for i in 0..frames {
        let c0 = thread_cpu();
        tap.frame(&report(Sent::auto(&outcome))).unwrap();
        cpu += thread_cpu() - c0;
        while let Ok(Some(_)) = peer.disparity.take() {
            received += 1;
        }
        let next = began + period.mul_f64(i as f64 + 1.0);
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    std::thread::sleep(Duration::from_millis(300));
    while let Ok(Some(_)) = peer.disparity.take() {
        received += 1;
    }
    tap.finish().unwrap();
    let c = *tap.meter().lock().unwrap();
    let n = c.frames - before.frames;
    let published = c.published - before.published;
    println!(
        "{n} frames of {w}x{h} 32FC1 ({} KB) at {fps} fps, {} dropped, {published} published, {received} received by the peer, {} write errors",
        w * h * 4 / 1000,
        c.dropped - before.dropped,
        c.write_errors
    );
    println!(
        "loop's thread: {:.4} ms per frame (slowest {:.4} ms) -- the copy into a spent buffer and the hand-off",
        (c.loop_s - before.loop_s) * 1e3 / n.max(1) as f64,
        c.loop_max_s * 1e3
    );
    println!(
        "loop's thread, CPU time: {:.4} ms per frame",
        cpu.as_secs_f64() * 1e3 / n.max(1) as f64
    );
    println!(
        "publishing thread: {:.3} ms per frame converting (NaN, bytes), {:.3} ms in publish (serialise + write; slowest {:.3} ms)",
        (c.convert_s - before.convert_s) * 1e3 / published.max(1) as f64,
        (c.write_s - before.write_s) * 1e3 / published.max(1) as f64,
        c.write_max_s * 1e3
    );
}
