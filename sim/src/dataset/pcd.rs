//! Binary PCD with the fields of conventions.md: x y z intensity (F4), t (F8), ring (U2),
//! object (I4); little-endian, 30 bytes a point.

use crate::lidar::scan::Point;

const FIELDS: &str = "FIELDS x y z intensity t ring object";
const RECORD: usize = 30;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PcdError {
    #[error("not a tacood PCD: {0}")]
    Format(String),
}

pub fn encode(points: &[Point]) -> Vec<u8> {
    let mut out = Vec::new();
    encode_into(points, &mut out);
    out
}

fn header(n: usize) -> String {
    format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n{FIELDS}\nSIZE 4 4 4 4 8 2 4\nTYPE F F F F F U I\nCOUNT 1 1 1 1 1 1 1\nWIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
}

fn record(p: &Point) -> [u8; RECORD] {
    let mut r = [0u8; RECORD];
    r[0..4].copy_from_slice(&p.xyz[0].to_le_bytes());
    r[4..8].copy_from_slice(&p.xyz[1].to_le_bytes());
    r[8..12].copy_from_slice(&p.xyz[2].to_le_bytes());
    r[12..16].copy_from_slice(&p.intensity.to_le_bytes());
    r[16..24].copy_from_slice(&p.t.to_le_bytes());
    r[24..26].copy_from_slice(&p.ring.to_le_bytes());
    r[26..30].copy_from_slice(&(p.object as i32).to_le_bytes());
    r
}

/// `encode` into `out` (cleared first; a buffer reused across files needs no fresh pages):
/// the header, then each point's 30 bytes assembled on the stack and appended in one copy.
pub fn encode_into(points: &[Point], out: &mut Vec<u8>) {
    let header = header(points.len());
    out.clear();
    out.reserve(header.len() + points.len() * RECORD);
    out.extend_from_slice(header.as_bytes());
    for p in points {
        out.extend_from_slice(&record(p));
    }
}

/// `encode` into page-aligned storage (the dataset writer's, written with direct I/O): the
/// same bytes, each record stored into its place in the buffer.
pub fn encode_pages(points: &[Point], out: &mut crate::export::pages::PageBuf) {
    let header = header(points.len());
    let bytes = out.resize(header.len() + points.len() * RECORD);
    let (head, data) = bytes.split_at_mut(header.len());
    head.copy_from_slice(header.as_bytes());
    for (p, r) in points.iter().zip(data.chunks_exact_mut(RECORD)) {
        r.copy_from_slice(&record(p));
    }
}

/// Read a file written by `encode`.
pub fn decode(bytes: &[u8]) -> Result<Vec<Point>, PcdError> {
    let marker = b"DATA binary\n";
    let end = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or_else(|| PcdError::Format("no `DATA binary` line".into()))?;
    let header = std::str::from_utf8(&bytes[..end])
        .map_err(|_| PcdError::Format("header is not text".into()))?;
    if !header.lines().any(|l| l == FIELDS) {
        return Err(PcdError::Format(format!("expected `{FIELDS}`")));
    }
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("POINTS "))
        .and_then(|v| v.trim().parse().ok())
        .ok_or_else(|| PcdError::Format("no POINTS line".into()))?;
    let data = &bytes[end + marker.len()..];
    if n.checked_mul(RECORD) != Some(data.len()) {
        return Err(PcdError::Format(format!(
            "{n} points need {n} x {RECORD} bytes of data, found {}",
            data.len()
        )));
    }
    let f4 = |b: &[u8]| f32::from_le_bytes(b.try_into().unwrap());
    Ok(data
        .chunks_exact(RECORD)
        .map(|r| Point {
            xyz: [f4(&r[0..4]), f4(&r[4..8]), f4(&r[8..12])],
            intensity: f4(&r[12..16]),
            t: f64::from_le_bytes(r[16..24].try_into().unwrap()),
            ring: u16::from_le_bytes(r[24..26].try_into().unwrap()),
            object: i32::from_le_bytes(r[26..30].try_into().unwrap()) as u32,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_truncation() {
        let p = Point {
            xyz: [1.0, -2.5, 0.25],
            intensity: 0.5,
            t: 12.345678901234,
            ring: 63,
            object: 7,
        };
        let bytes = encode(&[p, Point { object: 0, ..p }]);
        assert_eq!(decode(&bytes).unwrap(), vec![p, Point { object: 0, ..p }]);
        assert!(decode(&bytes[..bytes.len() - 1]).is_err());
        // A reused buffer holds exactly the new file.
        let mut buf = encode(&[p, p, p]);
        encode_into(&[p], &mut buf);
        assert_eq!(buf, encode(&[p]));
        let mut pages = crate::export::pages::PageBuf::default();
        encode_pages(&[p; 300], &mut pages);
        assert_eq!(pages.as_slice(), encode(&[p; 300]));
        encode_pages(&[p, p], &mut pages);
        assert_eq!(pages.as_slice(), encode(&[p, p]));
    }

    /// A point count whose data size overflows is an error, not a panic (an overflow in debug builds).
    #[test]
    fn a_huge_point_count_is_an_error() {
        let bytes = encode(&[]);
        let text =
            String::from_utf8(bytes).unwrap().replace("POINTS 0", "POINTS 18446744073709551615");
        let e = decode(text.as_bytes()).unwrap_err().to_string();
        assert!(e.contains("18446744073709551615 points need"), "{e}");
    }
}
