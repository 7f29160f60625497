//! The overlay: lines of text in an 8×8 bitmap font (font8x8) over a
//! translucent band at the top of the frame, the frame-time statistics it
//! shows, and the step-count heatmap's colours.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// A colour of the overlay, RGBA8.
pub type Rgba = [u8; 4];

/// Text colour of ordinary lines.
pub const TEXT: Rgba = [235, 235, 235, 255];
/// Text colour of errors.
pub const ERROR: Rgba = [255, 110, 90, 255];
/// Text colour of notes (a setting that could not be applied).
pub const NOTE: Rgba = [255, 210, 90, 255];
const BACKGROUND: Rgba = [0, 0, 0, 150];

/// The overlay's texels: `width` × `rows` RGBA8, packed little-endian in a
/// `u32` (red in the low byte), row 0 at the top of the frame.
pub struct Overlay {
    /// Width in pixels (the frame's).
    pub width: usize,
    /// Rows covered.
    pub rows: usize,
    /// The texels.
    pub texels: Vec<u32>,
}

fn pack(c: Rgba) -> u32 {
    u32::from_le_bytes(c)
}

/// Draws `lines` (text, colour) at `scale` pixels per font pixel, wrapped
/// to the frame's width, on a band as tall as the text.
pub fn draw(lines: &[(String, Rgba)], width: usize, height: usize, scale: usize) -> Overlay {
    let scale = scale.max(1);
    let cell = 8 * scale;
    let pad = 2 * scale;
    let cols = ((width.saturating_sub(2 * pad)) / cell).max(1);
    let mut wrapped: Vec<(String, Rgba)> = Vec::new();
    for (text, c) in lines {
        let chars: Vec<char> = text.chars().collect();
        if chars.is_empty() {
            continue;
        }
        for chunk in chars.chunks(cols) {
            wrapped.push((chunk.iter().collect(), *c));
        }
    }
    let rows = (wrapped.len() * (cell + scale) + 2 * pad).min(height);
    let mut texels = vec![pack(BACKGROUND); width * rows];
    for (li, (text, colour)) in wrapped.iter().enumerate() {
        let y0 = pad + li * (cell + scale);
        for (ci, ch) in text.chars().enumerate() {
            let glyph = font8x8::legacy::BASIC_LEGACY
                .get(ch as usize)
                .copied()
                .unwrap_or(font8x8::legacy::BASIC_LEGACY[b'?' as usize]);
            let x0 = pad + ci * cell;
            for (gy, bits) in glyph.iter().enumerate() {
                for gx in 0..8 {
                    if bits >> gx & 1 == 0 {
                        continue;
                    }
                    for sy in 0..scale {
                        for sx in 0..scale {
                            let (x, y) = (x0 + gx * scale + sx, y0 + gy * scale + sy);
                            if x < width && y < rows {
                                texels[y * width + x] = pack(*colour);
                            }
                        }
                    }
                }
            }
        }
    }
    Overlay { width, rows, texels }
}

impl Overlay {
    /// Blends the overlay onto an RGB8 image of the frame's width.
    pub fn blend_onto(&self, rgb: &mut [u8]) {
        for (i, t) in self.texels.iter().enumerate() {
            let [r, g, b, a] = t.to_le_bytes();
            let a = a as u32;
            let px = &mut rgb[i * 3..i * 3 + 3];
            for (d, s) in px.iter_mut().zip([r, g, b]) {
                *d = ((*d as u32 * (255 - a) + s as u32 * a + 127) / 255) as u8;
            }
        }
    }
}

/// The step-count colour map (blue, cyan, yellow, red) of `v` in [0, 1],
/// as display values; mirrored by `heat` in raymarch-gpu's `present.wgsl`.
pub fn heat(v: f32) -> [u8; 3] {
    let v = v.clamp(0.0, 1.0);
    [3.0, 2.0, 1.0].map(|c: f32| ((1.5 - (4.0 * v - c).abs()).clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
}

/// Frame times over the last second.
#[derive(Default)]
pub struct FrameTimes {
    recent: VecDeque<(Instant, f64)>,
}

impl FrameTimes {
    /// Records a frame that took `seconds`, ending now.
    pub fn push(&mut self, now: Instant, seconds: f64) {
        self.recent.push_back((now, seconds));
        while let Some(&(t, _)) = self.recent.front() {
            if now.duration_since(t) > Duration::from_secs(1) && self.recent.len() > 1 {
                self.recent.pop_front();
            } else {
                break;
            }
        }
    }

    /// The median frame time of the last second, in seconds.
    pub fn median(&self) -> Option<f64> {
        let mut v: Vec<f64> = self.recent.iter().map(|r| r.1).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Some(if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_inside_its_band() {
        let o = draw(&[("FPS 60".into(), TEXT)], 100, 50, 1);
        assert_eq!(o.rows, 8 + 1 + 4);
        let lit = o.texels.iter().filter(|&&t| t == pack(TEXT)).count();
        assert!(lit > 20, "{lit} text pixels");
        // Long lines wrap instead of being cut.
        let o = draw(&[("x".repeat(40), TEXT)], 100, 200, 1);
        assert_eq!(o.rows, 4 * 9 + 4);
    }

    #[test]
    fn blending_keeps_the_frame_outside_the_text() {
        let o = draw(&[("A".into(), TEXT)], 4, 50, 1);
        let mut rgb = vec![200u8; 4 * o.rows * 3];
        o.blend_onto(&mut rgb);
        // The background darkens; nothing is left at 200.
        assert!(rgb.iter().all(|&v| v != 200));
    }

    #[test]
    fn the_median_frame_time_ignores_outliers() {
        let mut f = FrameTimes::default();
        let t = Instant::now();
        for (i, s) in [0.010, 0.011, 0.5, 0.012, 0.010].iter().enumerate() {
            f.push(t + Duration::from_millis(10 * i as u64), *s);
        }
        assert_eq!(f.median(), Some(0.011));
        // Frames older than a second are dropped.
        f.push(t + Duration::from_secs(5), 0.02);
        assert_eq!(f.median(), Some(0.02));
    }

    #[test]
    fn the_heatmap_runs_from_blue_to_red() {
        assert_eq!(heat(0.0), [0, 0, 128]);
        assert_eq!(heat(1.0), [128, 0, 0]);
        assert_eq!(heat(0.5), [128, 255, 128]);
    }
}
