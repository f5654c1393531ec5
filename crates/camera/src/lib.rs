//! Frames in: cameras, recordings, video files, and the calibration that straightens
//! them.
//!
//! stereopilot's pipeline is *frames -> rectify -> match -> decide -> motor byte*. This
//! crate owns the first two arrows and nothing after them: it never matches, decides or
//! talks to a motor.
//!
//! # One trait for every source
//!
//! The run loop is written once, against [`FrameSource`]: `run` hands it two V4L2
//! webcams ([`v4l2::V4l2Source`]), a desk session hands it a recording
//! ([`replay::RecordingSource`]), an image folder ([`replay::FolderSource`]) or video
//! files ([`video::VideoSource`]), and tests hand it pairs in memory
//! ([`replay::MemorySource`]) wrapped in injected faults ([`testing::FaultySource`]).
//! The trait is small on purpose:
//!
//! * `next_pair(timeout)` never blocks longer than asked, so the loop can send the stop
//!   byte 200 ms after the last pair *and keep trying*, without a watchdog thread;
//! * every error says what to do next through [`SourceError::recovery`]: retry (a
//!   timeout, a corrupt frame), reopen with backoff (a camera unplugged), or give up;
//! * `Ok(None)` is the end of a finite stream and nothing else, so a stalled camera is
//!   never mistaken for a finished replay.
//!
//! # Plain frames
//!
//! A [`GrayFrame`] is owned bytes, row-major, stride equal to width; a [`StereoPair`]
//! adds the capture time of the later frame, the skew between the two, and a sequence
//! number. The matcher borrows `(data, width, height, stride)` and builds its own view,
//! so this crate does not depend on the matcher nor it on this crate.
//!
//! # Pure where it can be
//!
//! Everything that decides something is a pure function with its own tests, so the
//! hardware glue is thin: format negotiation ([`negotiate`]), control names and values
//! ([`controls`]), pairing by nearest timestamp ([`pairing`]), buffer conversion
//! including MJPEG ([`convert`]), calibration parsing and rectification maps
//! ([`calib`]). The V4L2 module only reads what a device offers, calls those, and runs
//! one capture thread per camera.
//!
//! # Rectification and recording
//!
//! [`calib::StereoCalibration::load`] reads OpenCV FileStorage YAML or a pair of ROS
//! camera_info files; [`calib::Rectifier`] builds fixed-point maps once and applies them
//! per frame without allocating. [`replay::Recorder`] writes pairs as PNG plus a CSV row
//! per pair (with columns the loop fills: decision and motor byte) and the settings, in
//! the format documented in [`replay`], which [`replay::RecordingSource`] plays back.
//! Record the *raw* pairs and rectify after reading them: a recording can then be
//! replayed with a better calibration.

#![deny(missing_docs)]

pub mod calib;
pub mod controls;
pub mod convert;
mod csv;
pub mod frame;
pub mod negotiate;
pub mod pairing;
pub mod replay;
pub mod source;
pub mod testing;
#[cfg(target_os = "linux")]
pub mod v4l2;
pub mod video;

pub use frame::{FrameError, GrayFrame, Side, StereoPair};
pub use source::{FrameSource, Pacer, Pacing, Recovery, SourceError, SourceInfo, SourceStats};

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_send<T: Send>() {}

    #[test]
    fn every_source_can_move_to_the_loop_thread() {
        assert_send::<replay::RecordingSource>();
        assert_send::<replay::FolderSource>();
        assert_send::<replay::MemorySource>();
        assert_send::<video::VideoSource>();
        assert_send::<testing::FaultySource<replay::MemorySource>>();
        #[cfg(target_os = "linux")]
        assert_send::<v4l2::V4l2Source>();
        assert_send::<calib::Rectifier>();
    }
}
