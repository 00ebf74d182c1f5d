//! What the bytes of an upload are before they are text: gzip is
//! decompressed (within a cap on the decompressed size, checked while
//! decompressing), and a spreadsheet is refused with what to do instead of
//! a parse error about its binary.

use super::error::RecordingError;
use std::borrow::Cow;
use std::io::Read;

/// The two bytes every gzip member starts with (RFC 1952).
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];
/// A zip archive's local file header: `.xlsx`, `.ods` and `.zip`.
const ZIP_MAGIC: [u8; 4] = *b"PK\x03\x04";
/// An OLE compound file: Excel 97–2003 `.xls`.
const OLE_MAGIC: [u8; 8] = [0xd0, 0xcf, 0x11, 0xe0, 0xa1, 0xb1, 0x1a, 0xe1];

/// The bytes to read as text: `bytes` themselves, or their gzip content
/// when they are gzip (at most `max_bytes` of it).
pub fn unwrap_container(bytes: &[u8], max_bytes: usize) -> Result<Cow<'_, [u8]>, RecordingError> {
    if bytes.starts_with(&ZIP_MAGIC) || bytes.starts_with(&OLE_MAGIC) {
        return Err(RecordingError::Spreadsheet {
            kind: if bytes.starts_with(&ZIP_MAGIC) {
                "a zip archive (an .xlsx or .ods workbook?)"
            } else {
                "an Excel 97–2003 workbook (.xls)"
            },
        });
    }
    if !bytes.starts_with(&GZIP_MAGIC) {
        return Ok(Cow::Borrowed(bytes));
    }
    gunzip(bytes, max_bytes).map(Cow::Owned)
}

/// Deflate's largest expansion, about 1032 : 1: a gzip trailer claiming more
/// than this many times the stream's size lies.
const MAX_DEFLATE_RATIO: usize = 1032;

/// Every gzip member of `bytes`, refused as soon as it exceeds `max_bytes`.
/// The buffer is sized once from the trailer's stated size (when it is one
/// the stream could hold), so a large file is not copied while it grows.
pub fn gunzip(bytes: &[u8], max_bytes: usize) -> Result<Vec<u8>, RecordingError> {
    let stated = bytes
        .len()
        .checked_sub(4)
        .and_then(|at| bytes.get(at..))
        .and_then(|t| <[u8; 4]>::try_from(t).ok())
        .map(|t| u32::from_le_bytes(t) as usize)
        .filter(|&n| n <= bytes.len().saturating_mul(MAX_DEFLATE_RATIO))
        .unwrap_or(0);
    let capacity = stated.max(bytes.len().saturating_mul(4)).min(max_bytes);
    let mut out = Vec::with_capacity(capacity);
    let decoder = flate2::read::MultiGzDecoder::new(bytes);
    // One byte over the cap tells "exactly at the cap" from "over it".
    let read = decoder
        .take(max_bytes as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| RecordingError::BadGzip {
            reason: e.to_string(),
        })?;
    if read > max_bytes {
        return Err(RecordingError::DecompressedTooLarge { max_bytes });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn gzip(data: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn gzip_is_opened_within_its_cap() {
        let text = b"time,cop_ap_mm\n0,1\n0.01,2\n";
        assert_eq!(unwrap_container(&gzip(text), 100).unwrap(), &text[..]);
        assert_eq!(unwrap_container(text, 100).unwrap(), &text[..]);
        // A bomb: 10 MB of zeros in a few kB, refused at the cap.
        let bomb = gzip(&vec![0u8; 10_000_000]);
        assert!(bomb.len() < 20_000);
        assert_eq!(
            unwrap_container(&bomb, 1_000_000),
            Err(RecordingError::DecompressedTooLarge {
                max_bytes: 1_000_000
            })
        );
        assert_eq!(
            unwrap_container(&gzip(text), text.len()).unwrap().len(),
            text.len()
        );
        // A truncated stream says so.
        let g = gzip(text);
        assert!(matches!(
            unwrap_container(&g[..g.len() - 5], 100),
            Err(RecordingError::BadGzip { .. })
        ));
    }

    #[test]
    fn spreadsheets_are_refused_with_what_to_do() {
        let e = unwrap_container(b"PK\x03\x04\x14\x00\x06\x00", 100).unwrap_err();
        assert!(e.to_string().contains("export the sheet as CSV"), "{e}");
        assert!(unwrap_container(&OLE_MAGIC, 100).is_err());
    }
}
