//! A fixed-capacity UTF-8 string for names and messages in payloads.

use iceoryx2::prelude::ZeroCopySend;

/// Fixed-capacity text: `len` bytes of UTF-8 in `bytes`. Invalid UTF-8 or an
/// out-of-range `len` read from shared memory decodes to `None`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::FixedText")]
pub struct FixedText<const N: usize> {
    pub len: u32,
    pub bytes: [u8; N],
}

impl<const N: usize> Default for FixedText<N> {
    fn default() -> Self {
        Self {
            len: 0,
            bytes: [0; N],
        }
    }
}

impl<const N: usize> FixedText<N> {
    /// Builds a text, truncating at a character boundary if `s` is too long.
    pub fn new(s: &str) -> Self {
        let mut out = Self::default();
        let mut end = s.len().min(N);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        out.bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        out.len = end as u32;
        out
    }

    /// The text, or `None` when the length or the encoding is invalid.
    pub fn as_str(&self) -> Option<&str> {
        let len = self.len as usize;
        if len > N {
            return None;
        }
        core::str::from_utf8(&self.bytes[..len]).ok()
    }
}

impl<const N: usize> core::fmt::Display for FixedText<N> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str().unwrap_or("<invalid text>"))
    }
}

/// Appends formatted text, truncating silently at capacity (never allocates).
impl<const N: usize> core::fmt::Write for FixedText<N> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let len = (self.len as usize).min(N);
        let mut end = s.len().min(N - len);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.bytes[len..len + end].copy_from_slice(&s.as_bytes()[..end]);
        self.len = (len + end) as u32;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips_and_truncates_at_char_boundary() {
        let t = FixedText::<4>::new("abé!");
        assert_eq!(t.as_str(), Some("abé"), "truncation must keep valid UTF-8");
        let bad = FixedText::<4> {
            len: 9,
            bytes: [0; 4],
        };
        assert_eq!(
            bad.as_str(),
            None,
            "an out-of-range length must be rejected"
        );
    }
}
