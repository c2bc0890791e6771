//! Semihosting output without `core::fmt` (whose code would bring panic paths and size): a fixed
//! line buffer, decimal and hexadecimal digits, one `SYS_WRITE` per line to the host's stdout.

use cortex_m_semihosting::syscall;

/// Bytes of one output line (longer lines are cut).
const CAP: usize = 1536;

/// One output line being built.
pub struct Line {
    buf: [u8; CAP],
    len: usize,
    /// Host file handle of `:tt` (stdout), or `usize::MAX` if it could not be opened.
    handle: usize,
}

impl Line {
    /// Opens the host's stdout (`:tt`, mode "w").
    pub fn new() -> Self {
        // SAFETY: SYS_OPEN with a NUL-terminated name, its length without the NUL, mode 4 ("w").
        let handle = unsafe { syscall!(OPEN, c":tt".as_ptr(), 4usize, 3usize) };
        Self {
            buf: [0; CAP],
            len: 0,
            handle,
        }
    }

    /// Empties the buffer.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends one byte (dropped when full).
    pub fn byte(&mut self, b: u8) {
        let n = self.len;
        if n < CAP {
            self.buf[n] = b;
            self.len = n + 1;
        }
    }

    /// Appends bytes.
    pub fn bytes(&mut self, s: &[u8]) {
        for &b in s {
            self.byte(b);
        }
    }

    /// Appends `v` in decimal.
    pub fn dec(&mut self, mut v: u32) {
        let mut digits = [0u8; 10];
        let mut n = 0;
        loop {
            if let Some(d) = digits.get_mut(n) {
                *d = b'0' + (v % 10) as u8;
                n += 1;
            }
            v /= 10;
            if v == 0 {
                break;
            }
        }
        for &d in digits.iter().take(n).rev() {
            self.byte(d);
        }
    }

    /// Appends `v` as 16 hexadecimal digits.
    pub fn hex64(&mut self, v: u64) {
        const HEX: &[u8; 16] = b"0123456789abcdef";
        for k in (0..16).rev() {
            self.byte(HEX[((v >> (4 * k)) & 0xf) as usize]);
        }
    }

    /// Writes the buffer to the host and empties it.
    pub fn flush(&mut self) {
        if self.handle != usize::MAX && self.len > 0 {
            let n = self.len.min(CAP);
            // SAFETY: SYS_WRITE of `n` initialised bytes of `buf` to an open host handle.
            unsafe { syscall!(WRITE, self.handle, self.buf.as_ptr(), n) };
        }
        self.len = 0;
    }
}
