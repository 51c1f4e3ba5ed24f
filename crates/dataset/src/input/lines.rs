//! Lines as the CSV readers see them: where the first lines of an input end, and a filter
//! that ends every line with LF whatever the file's convention (LF, CRLF, CR alone).

use std::io::{self, Read};

/// Longest line any CSV reader accepts (a row is a few hundred bytes); longer is an error
/// instead of a buffer growing without bound.
const MAX_LINE_BYTES: usize = 16 << 20;

/// The end (exclusive, line end included) of the first `lines` lines of `buf`, if that many
/// end in it. A CR at the very end of `buf` ends a line (its LF, if one follows, is not in
/// `buf` yet; the line's text is the same).
pub(crate) fn line_end(buf: &[u8], lines: usize) -> Option<usize> {
    let mut seen = 0;
    let mut i = 0;
    while i < buf.len() {
        match buf[i] {
            b'\n' => seen += 1,
            b'\r' => {
                if buf.get(i + 1) == Some(&b'\n') {
                    i += 1;
                }
                seen += 1;
            }
            _ => {}
        }
        i += 1;
        if seen == lines {
            return Some(i);
        }
    }
    None
}

/// `inner` with every line ended by LF: a CRLF (Windows) loses its CR and a CR alone (old
/// Mac files) becomes LF, so the CSV parser counts lines as an editor does whatever the
/// convention and however fields are quoted. Fails (rather than buffering without
/// bound) when a line grows longer than [`MAX_LINE_BYTES`], as a file without line breaks or
/// `/dev/zero` would.
pub(crate) fn line_ends<R: Read>(inner: R) -> LineEnds<R> {
    LineEnds {
        inner,
        buf: vec![0; 1 << 16].into_boxed_slice(),
        pos: 0,
        ready: 0,
        filled: 0,
        since_newline: 0,
    }
}

/// See [`line_ends`].
pub(crate) struct LineEnds<R> {
    inner: R,
    buf: Box<[u8]>,
    /// Next byte to hand out.
    pos: usize,
    /// End of the bytes ready to hand out; `ready..filled` is a CR waiting for the byte
    /// after it.
    ready: usize,
    filled: usize,
    since_newline: usize,
}

impl<R: Read> LineEnds<R> {
    /// Reads the next block and ends its lines with LF: a CRLF loses its CR, a CR alone
    /// becomes LF; a CR at the block's end waits for the next byte to say which it is.
    /// `false` at the end of the input.
    fn refill(&mut self) -> io::Result<bool> {
        let held = self.filled - self.ready;
        self.buf.copy_within(self.ready..self.filled, 0);
        self.pos = 0;
        self.ready = 0;
        self.filled = held;
        let n = loop {
            match self.inner.read(&mut self.buf[held..]) {
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                r => break r?,
            }
        };
        let eof = n == 0;
        let len = held + n;
        if len == 0 {
            return Ok(false);
        }
        // Compacted in place: `w` never passes `i`.
        let (mut w, mut i, mut hold) = (0, 0, false);
        while i < len {
            let b = self.buf[i];
            i += 1;
            if b == b'\r' {
                match self.buf[..len].get(i) {
                    Some(b'\n') => continue,
                    None if !eof => {
                        hold = true;
                        break;
                    }
                    _ => {
                        self.buf[w] = b'\n';
                        w += 1;
                        continue;
                    }
                }
            }
            self.buf[w] = b;
            w += 1;
        }
        self.ready = w;
        self.filled = w;
        if hold {
            self.buf[w] = b'\r';
            self.filled += 1;
        }
        match self.buf[..self.ready].iter().rposition(|&b| b == b'\n') {
            Some(i) => self.since_newline = self.ready - 1 - i,
            None => self.since_newline += self.ready,
        }
        if self.since_newline > MAX_LINE_BYTES {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("a line longer than {MAX_LINE_BYTES} bytes"),
            ));
        }
        Ok(true)
    }
}

impl<R: Read> Read for LineEnds<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        if out.is_empty() {
            return Ok(0);
        }
        while self.pos == self.ready {
            if !self.refill()? {
                return Ok(0);
            }
        }
        let n = (self.ready - self.pos).min(out.len());
        out[..n].copy_from_slice(&self.buf[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reads all of `bytes` through [`line_ends`], `step` bytes of input at a time.
    fn filtered(bytes: &[u8], step: usize) -> Vec<u8> {
        struct Trickle<'a>(&'a [u8], usize);
        impl Read for Trickle<'_> {
            fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
                let n = self.1.min(self.0.len()).min(buf.len());
                buf[..n].copy_from_slice(&self.0[..n]);
                self.0 = &self.0[n..];
                Ok(n)
            }
        }
        let mut out = Vec::new();
        line_ends(Trickle(bytes, step))
            .read_to_end(&mut out)
            .unwrap();
        out
    }

    #[test]
    fn every_line_ends_with_a_line_feed() {
        for step in [1, 2, 3, 7, 1 << 20] {
            assert_eq!(filtered(b"a,b\rc,d\r", step), b"a,b\nc,d\n", "{step}");
            assert_eq!(filtered(b"a\r\nb\r\n", step), b"a\nb\n", "{step}");
            assert_eq!(filtered(b"a\r\rb\n\r", step), b"a\n\nb\n\n", "{step}");
            assert_eq!(filtered(b"\r", step), b"\n", "{step}");
            assert_eq!(filtered(b"", step), b"", "{step}");
            assert_eq!(filtered(b"x\r\n\r", step), b"x\n\n", "{step}");
            assert_eq!(filtered(b"plain\nfile\n", step), b"plain\nfile\n", "{step}");
        }
    }

    #[test]
    fn line_ends_are_found_for_every_convention() {
        assert_eq!(line_end(b"ab\ncd\n", 1), Some(3));
        assert_eq!(line_end(b"ab\r\ncd\r\n", 1), Some(4));
        assert_eq!(line_end(b"ab\r\ncd\r\n", 2), Some(8));
        assert_eq!(line_end(b"ab\rcd\r", 2), Some(6));
        assert_eq!(line_end(b"ab", 1), None);
    }
}
