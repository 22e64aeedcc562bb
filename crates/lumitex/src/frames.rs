//! Frame ranges as in Rust: `A..B` is half-open (`0..48` is 48 frames), `A..=B`
//! inclusive, a single number one frame.

use crate::error::{Error, Result};

/// Largest number of frames in one range.
pub const MAX_FRAMES: u64 = 1_000_000;

/// A half-open range of frame numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRange {
    pub start: u32,
    pub end: u32,
}

impl FrameRange {
    pub fn len(&self) -> usize {
        (self.end - self.start) as usize
    }
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
    pub fn iter(&self) -> std::ops::Range<u32> {
        self.start..self.end
    }
}

impl std::str::FromStr for FrameRange {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let num = |x: &str| {
            x.trim().parse::<u32>().map_err(|_| {
                Error::param("frames", format!("'{x}' in '{s}' is not a frame number"))
            })
        };
        let (start, end) = if let Some((a, b)) = s.split_once("..=") {
            (
                num(a)?,
                num(b)?
                    .checked_add(1)
                    .ok_or_else(|| Error::param("frames", "end is too large"))?,
            )
        } else if let Some((a, b)) = s.split_once("..") {
            (num(a)?, num(b)?)
        } else {
            let a = num(s)?;
            (a, a + 1)
        };
        if end <= start {
            return Err(Error::param(
                "frames",
                format!("'{s}' is empty (ranges are half-open: 0..48 is 48 frames)"),
            ));
        }
        if (end - start) as u64 > MAX_FRAMES {
            return Err(Error::param(
                "frames",
                format!("'{s}' has more than {MAX_FRAMES} frames"),
            ));
        }
        Ok(FrameRange { start, end })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_open_inclusive_and_single() {
        assert_eq!("0..48".parse::<FrameRange>().unwrap().len(), 48);
        assert_eq!(
            "3..=5".parse::<FrameRange>().unwrap(),
            FrameRange { start: 3, end: 6 }
        );
        assert_eq!("7".parse::<FrameRange>().unwrap().len(), 1);
        assert!("5..5".parse::<FrameRange>().is_err());
        assert!("9..2".parse::<FrameRange>().is_err());
        assert!("a..b"
            .parse::<FrameRange>()
            .unwrap_err()
            .to_string()
            .contains("'a'"));
    }
}
