//! Frame sequences: a range of frame numbers `A..B`, the time of each
//! frame at a frame rate, and output paths with a `%d` / `%04d` pattern.
//!
//! ```
//! use raymarch::render::frames::{FrameRange, frame_path};
//! let r: FrameRange = "3..5".parse().unwrap();
//! assert_eq!(r.iter().collect::<Vec<_>>(), [3, 4, 5]);
//! assert_eq!(r.time(4, 24.0), 4.0 / 24.0);
//! assert_eq!(frame_path("out_%04d.png", 7).unwrap(), "out_0007.png");
//! ```

use std::fmt;
use std::str::FromStr;

/// Frames `start..=end` (both included), as `A..B` on the command line; `N` alone is one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    /// First frame.
    pub start: u32,
    /// Last frame (included).
    pub end: u32,
}

impl FrameRange {
    /// Number of frames.
    pub fn len(&self) -> u64 {
        self.end as u64 - self.start as u64 + 1
    }

    /// Always false: a range holds at least one frame.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The frame numbers.
    pub fn iter(&self) -> impl Iterator<Item = u32> {
        self.start..=self.end
    }

    /// Seconds at which frame `i` is taken at `fps` frames per second: `i / fps`.
    pub fn time(&self, i: u32, fps: f32) -> f32 {
        (i as f64 / fps as f64) as f32
    }
}

impl FromStr for FrameRange {
    type Err = String;
    fn from_str(s: &str) -> Result<FrameRange, String> {
        let num = |t: &str| {
            t.trim()
                .parse::<u32>()
                .map_err(|_| format!("expected a frame range A..B or a frame number, got `{s}`"))
        };
        let (start, end) = match s.split_once("..") {
            Some((a, b)) => (num(a)?, num(b.strip_prefix('=').unwrap_or(b))?),
            None => {
                let n = num(s)?;
                (n, n)
            }
        };
        if end < start {
            return Err(format!(
                "the range {s} is empty: its end {end} is before its start {start}"
            ));
        }
        Ok(FrameRange { start, end })
    }
}

impl fmt::Display for FrameRange {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "{}..{}", self.start, self.end)
    }
}

/// Where a `%d` pattern (`%d`, `%4d`, `%04d`) is in `pattern`: its byte
/// range, zero padding and width.
fn find_pattern(pattern: &str) -> Option<(usize, usize, bool, usize)> {
    let b = pattern.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let mut j = i + 1;
            let zero = b.get(j) == Some(&b'0');
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            if b.get(j) == Some(&b'd') {
                let width = pattern[i + 1..j].parse::<usize>().unwrap_or(0);
                return Some((i, j + 1, zero, width));
            }
        }
        i += 1;
    }
    None
}

/// True when `pattern` has a frame-number pattern (`%d`, `%04d`, ...).
pub fn has_pattern(pattern: &str) -> bool {
    find_pattern(pattern).is_some()
}

/// `pattern` with its first `%d` / `%0Nd` replaced by `frame`, or an error
/// when it has none or the width is absurd.
pub fn frame_path(pattern: &str, frame: u32) -> Result<String, String> {
    let (a, b, zero, width) =
        find_pattern(pattern).ok_or_else(|| format!("`{pattern}` has no frame number pattern such as %04d"))?;
    if width > 32 {
        return Err(format!("`{pattern}`: a frame number width of {width} is more than 32"));
    }
    let n = if zero {
        format!("{frame:0width$}")
    } else {
        format!("{frame:width$}")
    };
    Ok(format!("{}{n}{}", &pattern[..a], &pattern[b..]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_refuse() {
        assert_eq!("0..9".parse::<FrameRange>().unwrap().len(), 10);
        assert_eq!("5".parse::<FrameRange>().unwrap(), FrameRange { start: 5, end: 5 });
        assert_eq!("2..=4".parse::<FrameRange>().unwrap(), FrameRange { start: 2, end: 4 });
        assert!("9..3".parse::<FrameRange>().unwrap_err().contains("empty"));
        assert!("a..3".parse::<FrameRange>().is_err());
        assert!("-1..3".parse::<FrameRange>().is_err());
    }

    #[test]
    fn patterns_are_replaced() {
        assert_eq!(frame_path("f%d.png", 12).unwrap(), "f12.png");
        assert_eq!(frame_path("dir/f_%04d.png", 12).unwrap(), "dir/f_0012.png");
        assert_eq!(frame_path("f%3d.png", 1).unwrap(), "f  1.png");
        assert!(frame_path("f.png", 1).is_err());
        assert!(!has_pattern("100%.png"));
        assert!(has_pattern("x%05d"));
    }
}
