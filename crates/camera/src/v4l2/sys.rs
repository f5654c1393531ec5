//! The little of Video4Linux2 that stereopilot uses, over `libc` calls: the kernel's
//! structures (`linux/videodev2.h`) with their ioctl numbers, and a [`Device`] with one
//! method per request.
//!
//! Why our own and not a crate: `linuxvideo` 0.3 does not build for 32-bit targets (the
//! original robot's Cortex-A8 and Raspberry Pi OS 32-bit), `v4l` needs libclang at build
//! time, and capture needs about fifteen requests. Every call goes through the C library
//! (`open`, `ioctl`, `mmap`, `poll`, `close`), which is also what lets the tests put a fake
//! webcam in front of it with `LD_PRELOAD` (`tests/fake-v4l2`).
//!
//! The layouts are the kernel's for the target: `v4l2_buffer` holds a `struct timeval`
//! (32-bit fields on 32-bit ARM, the layout a 32-bit kernel's `VIDIOC_QBUF` expects) and
//! `v4l2_format` a union with pointers (8-byte aligned on 64-bit targets). The sizes are
//! checked at compile time against the kernel's, since the ioctl numbers carry them.

use std::ffi::CString;
use std::io;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;

pub const BUF_TYPE_VIDEO_CAPTURE: u32 = 1;
pub const MEMORY_MMAP: u32 = 1;
pub const FIELD_NONE: u32 = 1;

pub const CAP_VIDEO_CAPTURE: u32 = 0x0000_0001;
pub const CAP_STREAMING: u32 = 0x0400_0000;
pub const CAP_DEVICE_CAPS: u32 = 0x8000_0000;

pub const FRMSIZE_TYPE_DISCRETE: u32 = 1;
pub const FRMIVAL_TYPE_DISCRETE: u32 = 1;

pub const CTRL_TYPE_INTEGER: u32 = 1;
pub const CTRL_TYPE_BOOLEAN: u32 = 2;
pub const CTRL_TYPE_MENU: u32 = 3;
pub const CTRL_TYPE_BUTTON: u32 = 4;
pub const CTRL_TYPE_CTRL_CLASS: u32 = 6;
pub const CTRL_FLAG_DISABLED: u32 = 0x0001;
pub const CTRL_FLAG_READ_ONLY: u32 = 0x0004;
pub const CTRL_FLAG_WRITE_ONLY: u32 = 0x0040;
pub const CTRL_FLAG_NEXT_CTRL: u32 = 0x8000_0000;

pub const BUF_FLAG_ERROR: u32 = 0x0040;
pub const BUF_FLAG_TIMESTAMP_MASK: u32 = 0xe000;
pub const BUF_FLAG_TIMESTAMP_MONOTONIC: u32 = 0x2000;

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Capability {
    pub driver: [u8; 16],
    pub card: [u8; 32],
    pub bus_info: [u8; 32],
    pub version: u32,
    pub capabilities: u32,
    pub device_caps: u32,
    pub reserved: [u32; 3],
}

impl Capability {
    /// The capabilities of this node (`device_caps` where the driver fills it).
    pub fn node_caps(&self) -> u32 {
        if self.capabilities & CAP_DEVICE_CAPS != 0 {
            self.device_caps
        } else {
            self.capabilities
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct FmtDesc {
    pub index: u32,
    pub type_: u32,
    pub flags: u32,
    pub description: [u8; 32],
    pub pixelformat: u32,
    pub mbus_code: u32,
    pub reserved: [u32; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct FrmSizeStepwise {
    pub min_width: u32,
    pub max_width: u32,
    pub step_width: u32,
    pub min_height: u32,
    pub max_height: u32,
    pub step_height: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct FrmSizeEnum {
    pub index: u32,
    pub pixel_format: u32,
    pub type_: u32,
    /// `discrete` (width, height) is the first two words, `stepwise` all six.
    pub size: FrmSizeStepwise,
    pub reserved: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fract {
    pub numerator: u32,
    pub denominator: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct FrmIvalEnum {
    pub index: u32,
    pub pixel_format: u32,
    pub width: u32,
    pub height: u32,
    pub type_: u32,
    /// `discrete` is the first, `stepwise` min, max, step.
    pub ival: [Fract; 3],
    pub reserved: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct QueryCtrl {
    pub id: u32,
    pub type_: u32,
    pub name: [u8; 32],
    pub minimum: i32,
    pub maximum: i32,
    pub step: i32,
    pub default_value: i32,
    pub flags: u32,
    pub reserved: [u32; 2],
}

#[repr(C, packed)]
#[derive(Clone, Copy)]
pub struct QueryMenu {
    pub id: u32,
    pub index: u32,
    /// The item's name (the union's `value` for integer menus is not used).
    pub name: [u8; 32],
    pub reserved: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Control {
    pub id: u32,
    pub value: i32,
}

#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct PixFormat {
    pub width: u32,
    pub height: u32,
    pub pixelformat: u32,
    pub field: u32,
    pub bytesperline: u32,
    pub sizeimage: u32,
    pub colorspace: u32,
    pub priv_: u32,
    pub flags: u32,
    pub ycbcr_enc: u32,
    pub quantization: u32,
    pub xfer_func: u32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub union FormatUnion {
    pub pix: PixFormat,
    pub raw: [u8; 200],
    /// The kernel's union holds pointers (`v4l2_window`): pointer alignment.
    _align: [usize; 0],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Format {
    pub type_: u32,
    pub fmt: FormatUnion,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct CaptureParm {
    pub capability: u32,
    pub capturemode: u32,
    pub timeperframe: Fract,
    pub extendedmode: u32,
    pub readbuffers: u32,
    pub reserved: [u32; 4],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub union ParmUnion {
    pub capture: CaptureParm,
    pub raw: [u8; 200],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct StreamParm {
    pub type_: u32,
    pub parm: ParmUnion,
}

pub const CAP_TIMEPERFRAME: u32 = 0x1000;

#[repr(C)]
#[derive(Clone, Copy)]
pub struct RequestBuffers {
    pub count: u32,
    pub type_: u32,
    pub memory: u32,
    pub capabilities: u32,
    pub flags: u8,
    pub reserved: [u8; 3],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Timecode {
    pub type_: u32,
    pub flags: u32,
    pub frames: u8,
    pub seconds: u8,
    pub minutes: u8,
    pub hours: u8,
    pub userbits: [u8; 4],
}

#[repr(C)]
#[derive(Clone, Copy)]
pub union BufferM {
    pub offset: u32,
    pub userptr: libc::c_ulong,
    pub planes: *mut libc::c_void,
    pub fd: i32,
}

#[repr(C)]
#[derive(Clone, Copy)]
pub struct Buffer {
    pub index: u32,
    pub type_: u32,
    pub bytesused: u32,
    pub flags: u32,
    pub field: u32,
    pub timestamp: libc::timeval,
    pub timecode: Timecode,
    pub sequence: u32,
    pub memory: u32,
    pub m: BufferM,
    pub length: u32,
    pub reserved2: u32,
    pub request_fd: i32,
}

// The kernel's sizes, which the ioctl numbers encode.
#[cfg(target_pointer_width = "64")]
const _: () = {
    assert!(size_of::<Format>() == 208);
    assert!(size_of::<Buffer>() == 88);
};
#[cfg(target_pointer_width = "32")]
const _: () = {
    assert!(size_of::<Format>() == 204);
    assert!(size_of::<Buffer>() == 68);
};
const _: () = {
    assert!(size_of::<Capability>() == 104);
    assert!(size_of::<FmtDesc>() == 64);
    assert!(size_of::<FrmSizeEnum>() == 44);
    assert!(size_of::<FrmIvalEnum>() == 52);
    assert!(size_of::<QueryCtrl>() == 68);
    assert!(size_of::<QueryMenu>() == 44);
    assert!(size_of::<Control>() == 8);
    assert!(size_of::<PixFormat>() == 48);
    assert!(size_of::<StreamParm>() == 204);
    assert!(size_of::<RequestBuffers>() == 20);
};

/// `_IOC(dir, 'V', nr, size)` as in `asm-generic/ioctl.h` (x86, ARM, AArch64).
const fn ioc(dir: u32, nr: u32, size: usize) -> u32 {
    (dir << 30) | ((size as u32) << 16) | ((b'V' as u32) << 8) | nr
}
const fn iowr<T>(nr: u32) -> u32 {
    ioc(3, nr, size_of::<T>())
}

pub const VIDIOC_QUERYCAP: u32 = ioc(2, 0, size_of::<Capability>());
pub const VIDIOC_ENUM_FMT: u32 = iowr::<FmtDesc>(2);
pub const VIDIOC_S_FMT: u32 = iowr::<Format>(5);
pub const VIDIOC_REQBUFS: u32 = iowr::<RequestBuffers>(8);
pub const VIDIOC_QUERYBUF: u32 = iowr::<Buffer>(9);
pub const VIDIOC_QBUF: u32 = iowr::<Buffer>(15);
pub const VIDIOC_DQBUF: u32 = iowr::<Buffer>(17);
pub const VIDIOC_STREAMON: u32 = ioc(1, 18, size_of::<i32>());
pub const VIDIOC_STREAMOFF: u32 = ioc(1, 19, size_of::<i32>());
pub const VIDIOC_G_PARM: u32 = iowr::<StreamParm>(21);
pub const VIDIOC_S_PARM: u32 = iowr::<StreamParm>(22);
pub const VIDIOC_G_CTRL: u32 = iowr::<Control>(27);
pub const VIDIOC_S_CTRL: u32 = iowr::<Control>(28);
pub const VIDIOC_QUERYCTRL: u32 = iowr::<QueryCtrl>(36);
pub const VIDIOC_QUERYMENU: u32 = iowr::<QueryMenu>(37);
pub const VIDIOC_ENUM_FRAMESIZES: u32 = iowr::<FrmSizeEnum>(74);
pub const VIDIOC_ENUM_FRAMEINTERVALS: u32 = iowr::<FrmIvalEnum>(75);

/// A zeroed kernel structure.
pub fn zeroed<T: Copy>() -> T {
    // SAFETY: only used for the plain-data `#[repr(C)]` structures of this module, for
    // which all-zero bytes are a valid value (integers, byte arrays, a null pointer).
    unsafe { std::mem::zeroed() }
}

/// A NUL-terminated byte field as text.
pub fn text(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).trim().to_string()
}

/// An open V4L2 node.
#[derive(Debug)]
pub struct Device {
    fd: OwnedFd,
}

impl AsRawFd for Device {
    fn as_raw_fd(&self) -> RawFd {
        self.fd.as_raw_fd()
    }
}

impl Device {
    /// Opens `path` read-write and non-blocking (a dequeue with nothing ready says
    /// `EAGAIN`; waiting is `poll`'s job).
    pub fn open(path: &Path) -> io::Result<Self> {
        let c = CString::new(path.as_os_str().as_bytes())
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "NUL in device path"))?;
        // SAFETY: `c` is a valid NUL-terminated string for the duration of the call.
        let fd = unsafe {
            libc::open(
                c.as_ptr(),
                libc::O_RDWR | libc::O_NONBLOCK | libc::O_CLOEXEC,
            )
        };
        if fd < 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: `fd` was just returned by `open` and is owned by nobody else.
        Ok(Self {
            fd: unsafe { OwnedFd::from_raw_fd(fd) },
        })
    }

    /// One ioctl on a structure of the request's type; `EINTR` is retried.
    ///
    /// # Safety
    /// `request` must be a request whose argument is a `T` (the `VIDIOC_*` constants above
    /// with their structures).
    pub unsafe fn ioctl<T>(&self, request: u32, arg: &mut T) -> io::Result<()> {
        loop {
            // SAFETY: the caller guarantees `arg` is the structure `request` reads and
            // writes; it is a live, exclusive reference for the call.
            let r = unsafe {
                libc::ioctl(
                    self.fd.as_raw_fd(),
                    request as _,
                    arg as *mut T as *mut libc::c_void,
                )
            };
            if r >= 0 {
                return Ok(());
            }
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
    }

    pub fn capability(&self) -> io::Result<Capability> {
        let mut c: Capability = zeroed();
        // SAFETY: VIDIOC_QUERYCAP takes a v4l2_capability.
        unsafe { self.ioctl(VIDIOC_QUERYCAP, &mut c) }?;
        Ok(c)
    }

    /// The capture formats, in the driver's order.
    pub fn formats(&self) -> Vec<FmtDesc> {
        let mut out = Vec::new();
        for index in 0..64 {
            let mut d: FmtDesc = zeroed();
            d.index = index;
            d.type_ = BUF_TYPE_VIDEO_CAPTURE;
            // SAFETY: VIDIOC_ENUM_FMT takes a v4l2_fmtdesc.
            if unsafe { self.ioctl(VIDIOC_ENUM_FMT, &mut d) }.is_err() {
                break;
            }
            out.push(d);
        }
        out
    }

    /// The frame sizes of a format (one stepwise entry or discrete ones).
    pub fn frame_sizes(&self, fourcc: u32) -> Vec<FrmSizeEnum> {
        let mut out = Vec::new();
        for index in 0..256 {
            let mut s: FrmSizeEnum = zeroed();
            s.index = index;
            s.pixel_format = fourcc;
            // SAFETY: VIDIOC_ENUM_FRAMESIZES takes a v4l2_frmsizeenum.
            if unsafe { self.ioctl(VIDIOC_ENUM_FRAMESIZES, &mut s) }.is_err() {
                break;
            }
            let stepwise = s.type_ != FRMSIZE_TYPE_DISCRETE;
            out.push(s);
            if stepwise {
                break;
            }
        }
        out
    }

    /// The frame intervals of a format at a size.
    pub fn frame_intervals(&self, fourcc: u32, width: u32, height: u32) -> Vec<FrmIvalEnum> {
        let mut out = Vec::new();
        for index in 0..256 {
            let mut i: FrmIvalEnum = zeroed();
            i.index = index;
            i.pixel_format = fourcc;
            i.width = width;
            i.height = height;
            // SAFETY: VIDIOC_ENUM_FRAMEINTERVALS takes a v4l2_frmivalenum.
            if unsafe { self.ioctl(VIDIOC_ENUM_FRAMEINTERVALS, &mut i) }.is_err() {
                break;
            }
            let stepwise = i.type_ != FRMIVAL_TYPE_DISCRETE;
            out.push(i);
            if stepwise {
                break;
            }
        }
        out
    }

    /// Every control (by `V4L2_CTRL_FLAG_NEXT_CTRL`), disabled ones left out.
    pub fn controls(&self) -> Vec<QueryCtrl> {
        let mut out = Vec::new();
        let mut id = 0;
        for _ in 0..1024 {
            let mut q: QueryCtrl = zeroed();
            q.id = id | CTRL_FLAG_NEXT_CTRL;
            // SAFETY: VIDIOC_QUERYCTRL takes a v4l2_queryctrl.
            if unsafe { self.ioctl(VIDIOC_QUERYCTRL, &mut q) }.is_err() || q.id <= id {
                break;
            }
            id = q.id;
            if q.flags & CTRL_FLAG_DISABLED == 0 {
                out.push(q);
            }
        }
        out
    }

    /// A menu control's items (index, name); indexes the driver skips are left out.
    pub fn menu(&self, q: &QueryCtrl) -> Vec<(i32, String)> {
        let mut out = Vec::new();
        for index in q.minimum.max(0)..=q.maximum.min(q.minimum.max(0) + 255) {
            let mut m: QueryMenu = zeroed();
            m.id = q.id;
            m.index = index as u32;
            // SAFETY: VIDIOC_QUERYMENU takes a v4l2_querymenu.
            if unsafe { self.ioctl(VIDIOC_QUERYMENU, &mut m) }.is_ok() {
                let name = m.name;
                out.push((index, text(&name)));
            }
        }
        out
    }

    pub fn get_control(&self, id: u32) -> io::Result<i32> {
        let mut c = Control { id, value: 0 };
        // SAFETY: VIDIOC_G_CTRL takes a v4l2_control.
        unsafe { self.ioctl(VIDIOC_G_CTRL, &mut c) }?;
        Ok(c.value)
    }

    pub fn set_control(&self, id: u32, value: i32) -> io::Result<()> {
        let mut c = Control { id, value };
        // SAFETY: VIDIOC_S_CTRL takes a v4l2_control.
        unsafe { self.ioctl(VIDIOC_S_CTRL, &mut c) }
    }

    /// Asks for a capture format; the driver's answer (it may adjust any field).
    pub fn set_format(&self, width: u32, height: u32, fourcc: u32) -> io::Result<PixFormat> {
        let mut f: Format = zeroed();
        f.type_ = BUF_TYPE_VIDEO_CAPTURE;
        f.fmt.pix = PixFormat {
            width,
            height,
            pixelformat: fourcc,
            field: FIELD_NONE,
            ..PixFormat::default()
        };
        // SAFETY: VIDIOC_S_FMT takes a v4l2_format.
        unsafe { self.ioctl(VIDIOC_S_FMT, &mut f) }?;
        // SAFETY: the union's `pix` member is the one a capture format fills.
        Ok(unsafe { f.fmt.pix })
    }

    /// Asks for a frame interval; the one in force, if the driver can set it.
    pub fn set_frame_interval(&self, interval: Fract) -> io::Result<Option<Fract>> {
        let mut p: StreamParm = zeroed();
        p.type_ = BUF_TYPE_VIDEO_CAPTURE;
        // SAFETY: VIDIOC_G_PARM takes a v4l2_streamparm.
        unsafe { self.ioctl(VIDIOC_G_PARM, &mut p) }?;
        // SAFETY: `capture` is the member for a capture stream.
        if unsafe { p.parm.capture.capability } & CAP_TIMEPERFRAME == 0 {
            return Ok(None);
        }
        p.parm.capture = CaptureParm {
            timeperframe: interval,
            ..zeroed()
        };
        // SAFETY: VIDIOC_S_PARM takes a v4l2_streamparm.
        unsafe { self.ioctl(VIDIOC_S_PARM, &mut p) }?;
        // SAFETY: as above.
        Ok(Some(unsafe { p.parm.capture.timeperframe }))
    }

    /// Memory-mapped buffers, all queued, and the stream started.
    pub fn stream(self, count: u32) -> io::Result<Stream> {
        let mut req = RequestBuffers {
            count,
            type_: BUF_TYPE_VIDEO_CAPTURE,
            memory: MEMORY_MMAP,
            ..zeroed()
        };
        // SAFETY: VIDIOC_REQBUFS takes a v4l2_requestbuffers.
        unsafe { self.ioctl(VIDIOC_REQBUFS, &mut req) }?;
        if req.count == 0 {
            return Err(io::Error::other("the driver gave no buffers"));
        }
        let mut stream = Stream {
            device: self,
            maps: Vec::new(),
            streaming: false,
        };
        for index in 0..req.count {
            let mut b = capture_buffer(index);
            // SAFETY: VIDIOC_QUERYBUF takes a v4l2_buffer.
            unsafe { stream.device.ioctl(VIDIOC_QUERYBUF, &mut b) }?;
            let len = b.length as usize;
            // SAFETY: `offset` is the member the driver fills for MMAP buffers.
            let offset = unsafe { b.m.offset };
            // SAFETY: a shared read-write mapping of the driver's buffer `index`, at the
            // offset and length the driver gave; unmapped in `Stream::drop`.
            let ptr = unsafe {
                libc::mmap(
                    std::ptr::null_mut(),
                    len,
                    libc::PROT_READ | libc::PROT_WRITE,
                    libc::MAP_SHARED,
                    stream.device.as_raw_fd(),
                    offset as libc::off_t,
                )
            };
            if ptr == libc::MAP_FAILED {
                return Err(io::Error::last_os_error());
            }
            stream.maps.push((ptr, len));
            // SAFETY: VIDIOC_QBUF takes a v4l2_buffer.
            unsafe { stream.device.ioctl(VIDIOC_QBUF, &mut b) }?;
        }
        let mut kind = BUF_TYPE_VIDEO_CAPTURE as i32;
        // SAFETY: VIDIOC_STREAMON takes an int (the buffer type).
        unsafe { stream.device.ioctl(VIDIOC_STREAMON, &mut kind) }?;
        stream.streaming = true;
        Ok(stream)
    }
}

fn capture_buffer(index: u32) -> Buffer {
    Buffer {
        index,
        type_: BUF_TYPE_VIDEO_CAPTURE,
        memory: MEMORY_MMAP,
        ..zeroed()
    }
}

/// A streaming capture with its mapped buffers; stops and unmaps on drop.
pub struct Stream {
    device: Device,
    maps: Vec<(*mut libc::c_void, usize)>,
    streaming: bool,
}

// SAFETY: the mappings belong to this stream alone and are only read through `&mut self`
// (`dequeue`); moving the stream to its capture thread moves them with it.
unsafe impl Send for Stream {}

impl AsRawFd for Stream {
    fn as_raw_fd(&self) -> RawFd {
        self.device.as_raw_fd()
    }
}

/// One filled buffer, as [`Stream::dequeue`] hands it over.
pub struct Filled<'a> {
    pub data: &'a [u8],
    pub flags: u32,
    pub sequence: u32,
    pub timestamp: libc::timeval,
}

impl Stream {
    /// Takes a filled buffer (`Ok(None)`: none ready, `EAGAIN`), lets `f` read it and
    /// gives it back to the driver.
    pub fn dequeue<R>(&mut self, f: impl FnOnce(Filled<'_>) -> R) -> io::Result<Option<R>> {
        let mut b = capture_buffer(0);
        // SAFETY: VIDIOC_DQBUF takes a v4l2_buffer.
        match unsafe { self.device.ioctl(VIDIOC_DQBUF, &mut b) } {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
            Err(e) => return Err(e),
        }
        let &(ptr, len) = self
            .maps
            .get(b.index as usize)
            .ok_or_else(|| io::Error::other(format!("driver returned buffer {}", b.index)))?;
        let used = (b.bytesused as usize).min(len);
        // SAFETY: `ptr` maps `len >= used` bytes of buffer `b.index`, which the driver
        // handed to us by DQBUF and does not write until we queue it again below.
        let data = unsafe { std::slice::from_raw_parts(ptr as *const u8, used) };
        let r = f(Filled {
            data,
            flags: b.flags,
            sequence: b.sequence,
            timestamp: b.timestamp,
        });
        let mut q = capture_buffer(b.index);
        // SAFETY: VIDIOC_QBUF takes a v4l2_buffer.
        unsafe { self.device.ioctl(VIDIOC_QBUF, &mut q) }?;
        Ok(Some(r))
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        if self.streaming {
            let mut kind = BUF_TYPE_VIDEO_CAPTURE as i32;
            // SAFETY: VIDIOC_STREAMOFF takes an int (the buffer type).
            let _ = unsafe { self.device.ioctl(VIDIOC_STREAMOFF, &mut kind) };
        }
        for &(ptr, len) in &self.maps {
            // SAFETY: each pair is a mapping made in `Device::stream`, unmapped once.
            unsafe { libc::munmap(ptr, len) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ioctl_numbers_are_the_kernels() {
        // From linux/videodev2.h as compiled for this target.
        assert_eq!(VIDIOC_QUERYCAP, 0x8068_5600);
        assert_eq!(VIDIOC_ENUM_FMT, 0xc040_5602);
        assert_eq!(VIDIOC_STREAMON, 0x4004_5612);
        assert_eq!(VIDIOC_S_CTRL, 0xc008_561c);
        assert_eq!(VIDIOC_QUERYMENU, 0xc02c_5625);
        assert_eq!(VIDIOC_ENUM_FRAMEINTERVALS, 0xc034_564b);
        #[cfg(target_pointer_width = "64")]
        {
            assert_eq!(VIDIOC_S_FMT, 0xc0d0_5605);
            assert_eq!(VIDIOC_DQBUF, 0xc058_5611);
        }
        #[cfg(target_pointer_width = "32")]
        {
            assert_eq!(VIDIOC_S_FMT, 0xc0cc_5605);
            assert_eq!(VIDIOC_DQBUF, 0xc044_5611);
        }
    }

    #[test]
    fn text_fields_end_at_nul() {
        assert_eq!(text(b"uvcvideo\0\0junk"), "uvcvideo");
        assert_eq!(text(b"full"), "full");
    }
}
