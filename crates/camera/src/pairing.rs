//! Forming stereo pairs from two unsynchronised frame streams.
//!
//! Cheap webcams have no shared trigger: each runs on its own clock at roughly the same
//! rate, so the left and right frames of one "moment" can be up to half a frame period
//! apart, and a camera may drop a frame now and then. [`Pairer`] receives timestamped
//! frames from both cameras in any interleaving and hands out pairs made of the frames
//! that are nearest in time. It is pure (no clock, no threads), so every rule below is
//! tested with made-up timestamps.
//!
//! # Rules
//!
//! Look at the oldest waiting frame of each camera, call the older of the two `early`
//! and the other `late`:
//!
//! 1. If `early`'s camera already has a newer frame that is still not after `late`, that
//!    newer frame is nearer to `late`: `early` is stale and dropped.
//! 2. If `late - early` exceeds the maximum skew, no frame of the other camera can ever
//!    match `early` (all later ones are further away): `early` is dropped.
//! 3. Otherwise the pair is handed out **if it is certainly the nearest**: either
//!    `early`'s camera has already delivered its next frame (and it is after `late`, or
//!    rule 1 would have applied) and that one is no nearer, or the gap is at most half of
//!    `early`'s last frame interval, so a next frame (one interval on) cannot be nearer.
//!    Else it waits for `early`'s camera's next frame, which settles the question.
//!
//! Rule 3's shortcut keeps latency low at a steady frame rate: two free-running 30 fps
//! cameras are at most ~16.7 ms apart, which is within half an interval, so pairs go out
//! the moment their second frame arrives. Each camera's queue is bounded; when a camera
//! runs ahead, its oldest frames are dropped (and counted).

use std::collections::VecDeque;
use std::time::Duration;

use crate::frame::Side;

/// Frames kept per camera while waiting for a partner.
pub const QUEUE_LIMIT: usize = 4;

/// A matched pair out of a [`Pairer`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Matched<T> {
    /// Left payload.
    pub left: T,
    /// Right payload.
    pub right: T,
    /// Capture time of the later frame.
    pub timestamp: Duration,
    /// Time between the two captures.
    pub skew: Duration,
}

#[derive(Debug)]
struct Queue<T> {
    frames: VecDeque<(Duration, T)>,
    /// Gap between the two most recent frames pushed, once known.
    interval: Option<Duration>,
    last_pushed: Option<Duration>,
}

impl<T> Queue<T> {
    fn new() -> Self {
        Self {
            frames: VecDeque::new(),
            interval: None,
            last_pushed: None,
        }
    }
}

/// Pairs frames from two cameras by nearest timestamp; see the module docs.
#[derive(Debug)]
pub struct Pairer<T> {
    max_skew: Duration,
    left: Queue<T>,
    right: Queue<T>,
    dropped: u64,
}

impl<T> Pairer<T> {
    /// A pairer that never pairs frames more than `max_skew` apart.
    pub fn new(max_skew: Duration) -> Self {
        Self {
            max_skew,
            left: Queue::new(),
            right: Queue::new(),
            dropped: 0,
        }
    }

    /// Frames dropped so far (stale, unmatched, or pushed out of a full queue).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Forgets every waiting frame (after a reopen), keeping the drop count.
    pub fn clear(&mut self) {
        self.dropped += (self.left.frames.len() + self.right.frames.len()) as u64;
        self.left = Queue::new();
        self.right = Queue::new();
    }

    /// Adds a frame. A frame older than the previous one from the same camera is dropped
    /// (clocks that step backwards would otherwise break the ordering).
    pub fn push(&mut self, side: Side, timestamp: Duration, frame: T) {
        let q = match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        };
        if let Some(last) = q.last_pushed {
            if timestamp < last {
                self.dropped += 1;
                return;
            }
            q.interval = Some(timestamp - last);
        }
        q.last_pushed = Some(timestamp);
        q.frames.push_back((timestamp, frame));
        if q.frames.len() > QUEUE_LIMIT {
            q.frames.pop_front();
            self.dropped += 1;
        }
    }

    /// The next pair that the rules allow, if any. Call after every push until `None`.
    pub fn pop(&mut self) -> Option<Matched<T>> {
        loop {
            let (&(lt, _), &(rt, _)) = (self.left.frames.front()?, self.right.frames.front()?);
            let (early_side, early_t, late_t) = if lt <= rt {
                (Side::Left, lt, rt)
            } else {
                (Side::Right, rt, lt)
            };
            let gap = late_t - early_t;
            let early_q = match early_side {
                Side::Left => &mut self.left,
                Side::Right => &mut self.right,
            };
            let next_t = early_q.frames.get(1).map(|&(t, _)| t);
            // Rule 1: a newer frame of the early camera, not after `late`, is nearer.
            if matches!(next_t, Some(n) if n <= late_t) {
                early_q.frames.pop_front();
                self.dropped += 1;
                continue;
            }
            // Rule 2: too far apart, and everything later is further.
            if gap > self.max_skew {
                early_q.frames.pop_front();
                self.dropped += 1;
                continue;
            }
            // Rule 3: hand out only a pair that is certainly the nearest.
            let settled = match next_t {
                Some(n) => {
                    if n - late_t < gap {
                        // The next frame is nearer to `late`: `early` loses.
                        early_q.frames.pop_front();
                        self.dropped += 1;
                        continue;
                    }
                    true
                }
                None => matches!(early_q.interval, Some(iv) if gap * 2 <= iv),
            };
            if !settled {
                return None;
            }
            let (_, l) = self.left.frames.pop_front()?;
            let (_, r) = self.right.frames.pop_front()?;
            return Some(Matched {
                left: l,
                right: r,
                timestamp: late_t,
                skew: gap,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    /// Feeds `(side, time_ms)` events in order, returning `(left_ms, right_ms)` pairs.
    fn run(max_skew: u64, events: &[(Side, u64)]) -> (Vec<(u64, u64)>, u64) {
        let mut p = Pairer::new(ms(max_skew));
        let mut out = Vec::new();
        for &(side, t) in events {
            p.push(side, ms(t), t);
            while let Some(m) = p.pop() {
                assert_eq!(m.skew, ms(m.left.abs_diff(m.right)));
                assert_eq!(m.timestamp, ms(m.left.max(m.right)));
                out.push((m.left, m.right));
            }
        }
        (out, p.dropped())
    }

    use Side::{Left as L, Right as R};

    #[test]
    fn steady_offset_cameras_pair_as_soon_as_both_arrive() {
        // Right runs 10 ms behind left at 30 fps (33 ms).
        let mut ev = Vec::new();
        for i in 0..5 {
            ev.push((L, i * 33));
            ev.push((R, i * 33 + 10));
        }
        let (pairs, dropped) = run(20, &ev);
        // The first pair has no known interval yet, so it waits for left's next frame.
        assert_eq!(
            pairs,
            vec![(0, 10), (33, 43), (66, 76), (99, 109), (132, 142)]
        );
        assert_eq!(dropped, 0);
    }

    #[test]
    fn nearest_frame_wins_when_one_camera_lags_by_more_than_half_a_frame() {
        // Left at 0, 33, 66; right at 25, 58: right 25 is nearer to left 33 than to 0.
        let (pairs, dropped) = run(30, &[(L, 0), (L, 33), (R, 25), (L, 66), (R, 58)]);
        assert_eq!(pairs, vec![(33, 25), (66, 58)]);
        assert_eq!(dropped, 1);
    }

    #[test]
    fn frames_beyond_max_skew_are_never_paired() {
        let (pairs, dropped) = run(5, &[(L, 0), (R, 20), (L, 40), (R, 60)]);
        assert!(pairs.is_empty());
        assert!(dropped >= 2, "dropped {dropped}");
    }

    #[test]
    fn a_dropped_frame_on_one_side_does_not_shift_the_pairing() {
        // Right loses its frame at 43: left 33 must not be paired with right 76.
        let ev = [
            (L, 0),
            (R, 10),
            (L, 33),
            (L, 66),
            (R, 76),
            (L, 99),
            (R, 109),
        ];
        let (pairs, _) = run(20, &ev);
        assert_eq!(pairs, vec![(0, 10), (66, 76), (99, 109)]);
    }

    #[test]
    fn waits_when_the_nearest_partner_is_still_undecided() {
        let mut p = Pairer::new(ms(40));
        p.push(L, ms(0), 0u64);
        p.push(L, ms(33), 33);
        p.push(R, ms(50), 50);
        // Left 33 vs right 50: gap 17 > 33/2, so left 66 could still be nearer.
        assert_eq!(p.pop(), None);
        p.push(L, ms(60), 60);
        // Left 33 lost to left 60; right has no interval yet, so right 83 must settle it.
        assert_eq!(p.pop(), None);
        p.push(R, ms(83), 83);
        let m = p.pop().unwrap();
        assert_eq!((m.left, m.right), (60, 50));
    }

    #[test]
    fn queues_are_bounded_when_one_camera_is_silent() {
        let mut p = Pairer::new(ms(20));
        for i in 0..10u64 {
            p.push(L, ms(i * 33), i);
        }
        assert_eq!(p.pop(), None);
        assert_eq!(p.dropped(), 10 - QUEUE_LIMIT as u64);
    }

    #[test]
    fn backwards_timestamps_are_dropped() {
        let mut p = Pairer::new(ms(20));
        p.push(L, ms(50), 1u8);
        p.push(L, ms(40), 2u8);
        assert_eq!(p.dropped(), 1);
    }

    proptest::proptest! {
        /// Whatever the interleaving, pairs respect max skew, come in order, and never
        /// reuse a frame.
        #[test]
        fn invariants_hold_for_random_streams(
            l_gaps in proptest::collection::vec(1u64..60, 1..40),
            r_gaps in proptest::collection::vec(1u64..60, 1..40),
            r_offset in 0u64..40,
            max_skew in 0u64..40,
        ) {
            let mut ev = Vec::new();
            let mut t = 0;
            for g in &l_gaps { t += g; ev.push((t, L)); }
            let mut t = r_offset;
            for g in &r_gaps { t += g; ev.push((t, R)); }
            ev.sort();
            let ev: Vec<(Side, u64)> = ev.into_iter().map(|(t, s)| (s, t)).collect();
            let (pairs, dropped) = run(max_skew, &ev);
            let mut last = 0;
            for &(l, r) in &pairs {
                proptest::prop_assert!(l.abs_diff(r) <= max_skew);
                proptest::prop_assert!(l.max(r) >= last);
                last = l.max(r);
            }
            let mut ls: Vec<u64> = pairs.iter().map(|p| p.0).collect();
            ls.dedup();
            proptest::prop_assert_eq!(ls.len(), pairs.len());
            proptest::prop_assert!(2 * pairs.len() as u64 + dropped <= ev.len() as u64);
        }
    }
}
