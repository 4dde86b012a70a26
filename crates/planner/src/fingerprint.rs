//! FNV-1a 64, written as a `fmt::Write` sink so canonical text is hashed as it is formatted.

use std::fmt;

/// FNV-1a 64-bit hash state.
pub(crate) struct Fnv64(u64);

const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const PRIME: u64 = 0x0000_0100_0000_01b3;

impl Fnv64 {
    /// The empty-input state.
    pub(crate) fn new() -> Self {
        Fnv64(OFFSET)
    }
    /// Feeds bytes.
    pub(crate) fn update(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(PRIME);
        }
    }
    /// The hash as 16 lowercase hex digits.
    pub(crate) fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

impl fmt::Write for Fnv64 {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.update(s.as_bytes());
        Ok(())
    }
}

/// The fingerprint (FNV-1a 64, 16 hex digits) of a canonical text: for outputs whose rows are
/// determined by settings the caller writes out itself (`facegear basins`).
pub fn text_fingerprint(text: &str) -> String {
    let mut h = Fnv64::new();
    h.update(text.as_bytes());
    h.hex()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_vectors() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(Fnv64::new().hex(), "cbf29ce484222325");
        let mut h = Fnv64::new();
        h.update(b"a");
        assert_eq!(h.hex(), "af63dc4c8601ec8c");
        let mut h = Fnv64::new();
        h.update(b"foobar");
        assert_eq!(h.hex(), "85944171f73967e8");
        assert_eq!(text_fingerprint("foobar"), "85944171f73967e8");
    }
}
