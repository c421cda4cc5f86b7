//! `PageBuf`: a byte buffer whose storage starts on a 4096-byte boundary, so that
//! `write_unsynced` can hand it to the disk with direct I/O (no copy into the page cache).

/// The alignment direct I/O needs on every common disk and filesystem (a logical block size
/// of 512 or 4096 bytes; a memory page).
pub const ALIGN: usize = 4096;

#[derive(Clone, Copy)]
#[repr(C, align(4096))]
struct Page([u8; ALIGN]);

/// Bytes `0..len` of whole, aligned pages (reused: growing zeroes only the new pages).
#[derive(Default)]
pub struct PageBuf {
    pages: Vec<Page>,
    len: usize,
}

impl std::fmt::Debug for PageBuf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PageBuf({} bytes)", self.len)
    }
}

impl PageBuf {
    /// `len` bytes to fill (whatever the buffer held before, or zeros).
    pub fn resize(&mut self, len: usize) -> &mut [u8] {
        let pages = len.div_ceil(ALIGN);
        if self.pages.len() < pages {
            self.pages.resize(pages, Page([0; ALIGN]));
        }
        self.len = len;
        &mut self.all_mut()[..len]
    }

    pub fn as_slice(&self) -> &[u8] {
        // SAFETY: `Page` is `repr(C)` around a byte array (no padding), so the pages are
        // `pages.len() * ALIGN` initialised bytes, and `len` never exceeds that.
        unsafe { std::slice::from_raw_parts(self.pages.as_ptr().cast::<u8>(), self.len) }
    }

    fn all_mut(&mut self) -> &mut [u8] {
        // SAFETY: as in `as_slice`, borrowed mutably through `self`.
        unsafe {
            std::slice::from_raw_parts_mut(
                self.pages.as_mut_ptr().cast::<u8>(),
                self.pages.len() * ALIGN,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_and_exact() {
        let mut b = PageBuf::default();
        assert!(b.as_slice().is_empty());
        b.resize(5000).copy_from_slice(&[7; 5000]);
        assert_eq!(b.as_slice(), &[7; 5000][..]);
        assert_eq!(b.as_slice().as_ptr() as usize % ALIGN, 0);
        b.resize(3).copy_from_slice(b"abc");
        assert_eq!(b.as_slice(), b"abc");
    }
}
