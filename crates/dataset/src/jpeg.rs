//! The image height from a JPEG's frame header (SOFn marker), reading only the header segments.

use std::io::{self, BufRead, BufReader, Seek, SeekFrom};
use std::path::Path;

/// Reads `(width, height)` in pixels from the SOF segment of a JPEG file without decoding it.
///
/// Walks the marker segments from SOI and stops at the first start-of-frame marker
/// (`FFC0`–`FFCF` except `FFC4` DHT, `FFC8` JPG and `FFCC` DAC). Errors (as `InvalidData`) if the
/// file is not a JPEG or the scan starts before any frame header.
pub fn jpeg_size(path: &Path) -> io::Result<(u32, u32)> {
    let file = std::fs::File::open(path)?;
    jpeg_size_from(BufReader::with_capacity(4096, file))
}

fn bad(message: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, message.to_string())
}

/// [`jpeg_size`] on any seekable reader.
pub(crate) fn jpeg_size_from<R: BufRead + Seek>(mut r: R) -> io::Result<(u32, u32)> {
    let mut soi = [0u8; 2];
    r.read_exact(&mut soi)
        .map_err(|_| bad("not a JPEG: too short"))?;
    if soi != [0xFF, 0xD8] {
        return Err(bad("not a JPEG: no SOI marker"));
    }
    loop {
        // A marker is one or more 0xFF fill bytes followed by the marker code.
        let mut byte = [0u8; 1];
        r.read_exact(&mut byte)
            .map_err(|_| bad("JPEG ends before a frame header"))?;
        if byte[0] != 0xFF {
            return Err(bad("JPEG: expected a marker"));
        }
        let mut code = 0xFF;
        while code == 0xFF {
            r.read_exact(&mut byte)
                .map_err(|_| bad("JPEG ends before a frame header"))?;
            code = byte[0];
        }
        match code {
            // Stand-alone markers carry no length.
            0x01 | 0xD0..=0xD7 => continue,
            0xD9 => return Err(bad("JPEG ends (EOI) before a frame header")),
            0xDA => return Err(bad("JPEG scan starts before a frame header")),
            _ => {}
        }
        let mut len = [0u8; 2];
        r.read_exact(&mut len)
            .map_err(|_| bad("JPEG: truncated segment"))?;
        let len = u16::from_be_bytes(len);
        if len < 2 {
            return Err(bad("JPEG: segment length below 2"));
        }
        let is_sof = matches!(code, 0xC0..=0xCF) && !matches!(code, 0xC4 | 0xC8 | 0xCC);
        if is_sof {
            // Payload: precision (1 byte), height (2), width (2), components …
            let mut head = [0u8; 5];
            r.read_exact(&mut head)
                .map_err(|_| bad("JPEG: truncated frame header"))?;
            let height = u16::from_be_bytes([head[1], head[2]]);
            let width = u16::from_be_bytes([head[3], head[4]]);
            if height == 0 {
                // Height 0 means "defined by a later DNL marker": too rare to support.
                return Err(bad("JPEG: frame header gives height 0 (DNL)"));
            }
            return Ok((u32::from(width), u32::from(height)));
        }
        r.seek(SeekFrom::Current(i64::from(len) - 2))?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// A header-only JPEG: SOI, an APP0 segment, a DQT-like filler, then SOF0 (or SOF2).
    pub(crate) fn fake_jpeg(width: u16, height: u16, sof: u8) -> Vec<u8> {
        let mut v = vec![0xFF, 0xD8];
        v.extend_from_slice(&[0xFF, 0xE0, 0x00, 0x10]);
        v.extend_from_slice(b"JFIF\0\x01\x01\0\0\x01\0\x01\0\0");
        v.extend_from_slice(&[0xFF, 0xFF, 0xDB, 0x00, 0x04, 0x00, 0x00]);
        v.extend_from_slice(&[0xFF, sof, 0x00, 0x11, 0x08]);
        v.extend_from_slice(&height.to_be_bytes());
        v.extend_from_slice(&width.to_be_bytes());
        v.extend_from_slice(&[3, 1, 0x22, 0, 2, 0x11, 1, 3, 0x11, 1]);
        v.extend_from_slice(&[0xFF, 0xD9]);
        v
    }

    #[test]
    fn reads_size_of_baseline_and_progressive_headers() {
        for sof in [0xC0, 0xC2] {
            let bytes = fake_jpeg(640, 427, sof);
            assert_eq!(jpeg_size_from(Cursor::new(bytes)).unwrap(), (640, 427));
        }
    }

    #[test]
    fn skips_huffman_tables_which_share_the_sof_range() {
        let mut v = vec![0xFF, 0xD8, 0xFF, 0xC4, 0x00, 0x05, 1, 2, 3];
        v.extend_from_slice(&fake_jpeg(10, 20, 0xC1)[2..]);
        assert_eq!(jpeg_size_from(Cursor::new(v)).unwrap(), (10, 20));
    }

    #[test]
    fn rejects_non_jpeg_and_truncated_files() {
        assert!(jpeg_size_from(Cursor::new(b"\x89PNG....".to_vec())).is_err());
        let bytes = fake_jpeg(640, 427, 0xC0);
        for cut in [1, 3, 10, 24] {
            assert!(
                jpeg_size_from(Cursor::new(bytes[..cut].to_vec())).is_err(),
                "cut {cut}"
            );
        }
        let scan_first = vec![0xFF, 0xD8, 0xFF, 0xDA, 0x00, 0x02];
        assert!(jpeg_size_from(Cursor::new(scan_first)).is_err());
    }
}
