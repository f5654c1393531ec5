//! Why parameters or a frame were refused, and the fallible allocation that turns an absurd
//! size into an error.

use thiserror::Error;

use crate::base::params::ConfigError;

/// Why a frame could not be matched.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum MatchError {
    /// An image or the output does not have the size the matcher was built for.
    #[error("{what} is {got_w}x{got_h}, but the matcher was built for {want_w}x{want_h}")]
    SizeMismatch {
        /// Which buffer: "left image", "right image" or "output".
        what: &'static str,
        /// Its width.
        got_w: usize,
        /// Its height.
        got_h: usize,
        /// Expected width.
        want_w: usize,
        /// Expected height.
        want_h: usize,
    },
}

/// `n` zeros (`None`: a count that overflowed), or [`ConfigError::OutOfMemory`] where the
/// allocator refuses: the buffers that grow with the image are allocated fallibly, so an
/// absurd size is an error, not an abort.
pub(crate) fn try_zeroed<T: Clone + Default>(
    n: Option<usize>,
    what: &'static str,
) -> Result<Vec<T>, ConfigError> {
    let size = |n: usize| (n as u64).saturating_mul(std::mem::size_of::<T>() as u64);
    let n = n.ok_or(ConfigError::OutOfMemory {
        what,
        bytes: u64::MAX,
    })?;
    let mut v = Vec::new();
    v.try_reserve_exact(n)
        .map_err(|_| ConfigError::OutOfMemory {
            what,
            bytes: size(n),
        })?;
    v.resize(n, T::default());
    Ok(v)
}

/// The bytes of `n` elements of `T`, saturating: what a memory estimate counts.
pub(crate) fn bytes_of<T>(n: u64) -> u64 {
    n.saturating_mul(std::mem::size_of::<T>() as u64)
}
