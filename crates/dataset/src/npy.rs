//! A streaming `.npy` (format 1.0) writer for little-endian float64 arrays whose first
//! dimension is only known at the end.
//!
//! The header is written with room for a 20-digit row count and padded with spaces to a fixed
//! 128 bytes; [`NpyWriter::finish`] seeks back and rewrites it with the real count, so rows can
//! be streamed without being counted first.

use std::io::{self, Seek, SeekFrom, Write};

/// Total header length (magic, version, length field, dict, padding, newline); a multiple of 64.
pub(crate) const HEADER_LEN: usize = 128;

/// The header for a `<f8` C-order array of `shape`, padded to [`HEADER_LEN`] bytes.
pub(crate) fn header(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_text}, }}");
    let mut out = Vec::with_capacity(HEADER_LEN);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    let body_len = HEADER_LEN - 10;
    out.extend_from_slice(&(body_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    // The caller keeps shapes small enough (row count < 10^20, few dimensions).
    out.resize(HEADER_LEN - 1, b' ');
    out.push(b'\n');
    out
}

/// Writes rows of a float64 array of shape `(rows, inner…)` to a seekable sink.
#[derive(Debug)]
pub(crate) struct NpyWriter<W: Write + Seek> {
    sink: W,
    inner: Vec<usize>,
    row_len: usize,
    rows: usize,
}

impl<W: Write + Seek> NpyWriter<W> {
    /// Starts an array whose rows have shape `inner`.
    pub(crate) fn new(mut sink: W, inner: &[usize]) -> io::Result<Self> {
        let mut shape = vec![0];
        shape.extend_from_slice(inner);
        sink.write_all(&header(&shape))?;
        Ok(Self {
            sink,
            inner: inner.to_vec(),
            row_len: inner.iter().product(),
            rows: 0,
        })
    }

    /// Appends one row of exactly `row_len` values (the product of the inner shape).
    pub(crate) fn write_row(&mut self, values: &[f64]) -> io::Result<()> {
        debug_assert_eq!(values.len(), self.row_len);
        let mut buf = Vec::with_capacity(values.len() * 8);
        for v in values {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        self.sink.write_all(&buf)?;
        self.rows += 1;
        Ok(())
    }

    /// Appends a row of NaN (a failed fit).
    pub(crate) fn write_nan_row(&mut self) -> io::Result<()> {
        let nan = vec![f64::NAN; self.row_len];
        self.write_row(&nan)
    }

    /// Patches the row count into the header and returns the sink, flushed.
    pub(crate) fn finish(mut self) -> io::Result<W> {
        let mut shape = vec![self.rows];
        shape.extend_from_slice(&self.inner);
        self.sink.flush()?;
        self.sink.seek(SeekFrom::Start(0))?;
        self.sink.write_all(&header(&shape))?;
        self.sink.flush()?;
        Ok(self.sink)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    #[test]
    fn header_is_fixed_length_and_parses_back() {
        for shape in [vec![0usize, 1256, 3], vec![usize::MAX, 3, 3], vec![7]] {
            let h = header(&shape);
            assert_eq!(h.len(), HEADER_LEN);
            assert_eq!(h.len() % 64, 0);
            let len = u16::from_le_bytes([h[8], h[9]]) as usize;
            assert_eq!(10 + len, HEADER_LEN);
            assert_eq!(*h.last().unwrap(), b'\n');
        }
        assert!(String::from_utf8_lossy(&header(&[7])).contains("'shape': (7,), }"));
    }

    #[test]
    fn streamed_rows_read_back_with_npyz() {
        let mut w = NpyWriter::new(Cursor::new(Vec::new()), &[2, 3]).unwrap();
        w.write_row(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        w.write_nan_row().unwrap();
        w.write_row(&[-0.5; 6]).unwrap();
        let bytes = w.finish().unwrap().into_inner();
        let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
        assert_eq!(npy.shape(), &[3, 2, 3]);
        let data: Vec<f64> = npy.into_vec().unwrap();
        assert_eq!(&data[..6], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert!(data[6..12].iter().all(|v| v.is_nan()));
        assert_eq!(&data[12..], &[-0.5; 6]);
    }
}
