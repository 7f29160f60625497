//! Boolean and smooth combination of distances.
//!
//! The smooth minimum is iq's normalized polynomial smooth minimum
//! (<https://iquilezles.org/articles/smin/>): the blend radius `k` is the
//! largest amount the result lies below `min(a, b)`, reached where `a == b`.
//! Each function also returns the blend factor, the weight of `b`, so that
//! materials can be mixed with the shape.

use serde::{Deserialize, Serialize};

/// The polynomial used by a smooth blend.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Blend {
    /// C1 continuous; influence extends to |a − b| < 4k.
    #[default]
    Quadratic,
    /// C2 continuous; influence extends to |a − b| < 6k.
    Cubic,
}

impl Blend {
    /// How far apart two distances can be and still blend: |a − b| < `support`·k.
    pub fn support(self) -> f32 {
        match self {
            Blend::Quadratic => 4.0,
            Blend::Cubic => 6.0,
        }
    }

    /// Encoded form stored in the compiled scene.
    pub fn code(self) -> f32 {
        match self {
            Blend::Quadratic => 0.0,
            Blend::Cubic => 1.0,
        }
    }

    /// Inverse of [`Blend::code`].
    pub fn from_code(c: f32) -> Blend {
        if c > 0.5 {
            Blend::Cubic
        } else {
            Blend::Quadratic
        }
    }
}

/// Most children an n-ary smooth union blends at one point: the nearest
/// this many within the blend's support are folded, the rest dropped.
pub const BLEND_CAPACITY: usize = 24;

/// Smooth minimum of `a` and `b` with radius `k`: (distance, weight of `b`).
// iq smin, normalized polynomial with blend factor: h = 1 - min(|a-b|/(4k),1); w = h^2; (min - w k, w/2 or 1 - w/2)
#[inline]
pub fn smin(a: f32, b: f32, k: f32, blend: Blend) -> (f32, f32) {
    if k <= 0.0 {
        return if a <= b { (a, 0.0) } else { (b, 1.0) };
    }
    // The product by the support's reciprocal, rather than a division,
    // keeps the divide off the chain of a fold's values.
    let h = 1.0 - ((a - b).abs() * (1.0 / (blend.support() * k))).min(1.0);
    let w = match blend {
        Blend::Quadratic => h * h,
        Blend::Cubic => h * h * h,
    };
    let m = w * 0.5;
    let s = w * k;
    if a < b {
        (a - s, m)
    } else {
        (b - s, 1.0 - m)
    }
}

/// Smooth maximum: −smin(−a, −b); (distance, weight of `b`).
#[inline]
pub fn smax(a: f32, b: f32, k: f32, blend: Blend) -> (f32, f32) {
    let (d, m) = smin(-a, -b, k, blend);
    (-d, m)
}

/// Hard union of two distances: (distance, weight of `b`, 0 or 1).
#[inline]
pub fn union(a: f32, b: f32) -> (f32, f32) {
    if b < a {
        (b, 1.0)
    } else {
        (a, 0.0)
    }
}

/// Hard intersection of two distances: (distance, weight of `b`, 0 or 1).
#[inline]
pub fn intersect(a: f32, b: f32) -> (f32, f32) {
    if b > a {
        (b, 1.0)
    } else {
        (a, 0.0)
    }
}

/// Symmetric difference: inside exactly one of the two.
// max(min(a,b), -max(a,b))
#[inline]
pub fn xor(a: f32, b: f32) -> (f32, f32) {
    let (lo, hi) = if a <= b { (a, 0.0) } else { (b, 1.0) };
    let other = 1.0 - hi;
    let hi_d = a.max(b);
    if lo >= -hi_d {
        (lo, hi)
    } else {
        (-hi_d, other)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smin_is_min_outside_support_and_k_below_at_equality() {
        for blend in [Blend::Quadratic, Blend::Cubic] {
            let k = 0.25;
            let far = blend.support() * k + 1e-3;
            assert_eq!(smin(1.0, 1.0 + far, k, blend), (1.0, 0.0));
            assert_eq!(smin(1.0 + far, 1.0, k, blend), (1.0, 1.0));
            let (d, m) = smin(0.5, 0.5, k, blend);
            assert!((d - (0.5 - k)).abs() < 1e-6, "{d}");
            assert!((m - 0.5).abs() < 1e-6);
        }
    }

    #[test]
    fn smin_is_continuous_and_below_min() {
        for blend in [Blend::Quadratic, Blend::Cubic] {
            let k = 0.3;
            let mut prev = smin(0.0, -3.0, k, blend).0;
            for i in 1..=6000 {
                let b = -3.0 + i as f32 * 1e-3;
                let (d, m) = smin(0.0, b, k, blend);
                assert!(d <= 0.0f32.min(b) + 1e-7);
                assert!(d >= 0.0f32.min(b) - k - 1e-6);
                assert!((0.0..=1.0).contains(&m));
                assert!((d - prev).abs() <= 1.01e-3, "jump at b={b}");
                prev = d;
            }
        }
    }

    #[test]
    fn xor_is_inside_exactly_one() {
        for (a, b) in [(-1.0, 2.0), (2.0, -1.0), (-1.0, -0.5), (1.0, 0.5)] {
            let inside = (a < 0.0) != (b < 0.0);
            assert_eq!(xor(a, b).0 < 0.0, inside, "a={a} b={b}");
        }
    }
}
