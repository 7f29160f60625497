//! Plain geometry at the bottom of the crate: axis-aligned bounding boxes,
//! possibly infinite. Everything may use it; it uses nothing of the crate.

use glam::Vec3;

/// An axis-aligned box. Components may be infinite (a plane, infinite
/// repetition). An empty box has `min > max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: Vec3,
    /// Upper corner.
    pub max: Vec3,
}

impl Default for Aabb {
    /// The empty box.
    fn default() -> Self {
        Aabb::EMPTY
    }
}

impl Aabb {
    /// Contains nothing; the identity of [`Aabb::union`].
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::INFINITY,
        max: Vec3::NEG_INFINITY,
    };
    /// Contains everything.
    pub const INFINITE: Aabb = Aabb {
        min: Vec3::NEG_INFINITY,
        max: Vec3::INFINITY,
    };

    /// The box from `min` to `max`.
    pub fn new(min: Vec3, max: Vec3) -> Aabb {
        Aabb { min, max }
    }

    /// The box centred on `c` with half extents `h`.
    pub fn centered(c: Vec3, h: Vec3) -> Aabb {
        Aabb { min: c - h, max: c + h }
    }

    /// The smallest box holding all the points.
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Aabb {
        points.into_iter().fold(Aabb::EMPTY, |b, p| b.grow(p))
    }

    /// This box grown to hold `p`.
    pub fn grow(self, p: Vec3) -> Aabb {
        Aabb {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The smallest box holding both.
    pub fn union(self, o: Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// The overlap of both (possibly empty).
    pub fn intersect(self, o: Aabb) -> Aabb {
        Aabb {
            min: self.min.max(o.min),
            max: self.max.min(o.max),
        }
    }

    /// Grown by `r` on every side.
    pub fn inflate(self, r: f32) -> Aabb {
        self.inflate_by(Vec3::splat(r))
    }

    /// Grown by `r` per axis. An inverted box (the intersection of
    /// disjoint boxes) grows too, and may become a real one: the points
    /// within `r` of every box of an intersection lie in the grown
    /// intersection, which is what `round` and `onion` of a disjoint
    /// intersection need. [`Aabb::EMPTY`] stays empty (∞ ± r = ∞).
    pub fn inflate_by(self, r: Vec3) -> Aabb {
        Aabb {
            min: self.min - r,
            max: self.max + r,
        }
    }

    /// True when the box holds no point.
    pub fn is_empty(&self) -> bool {
        self.min.cmpgt(self.max).any()
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }

    /// True when `p` is inside or on the boundary.
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// True when `o` lies inside this box.
    pub fn contains_box(&self, o: &Aabb) -> bool {
        o.is_empty() || (o.min.cmpge(self.min).all() && o.max.cmple(self.max).all())
    }

    /// Euclidean distance from `p` to the box; 0 inside. Infinite when empty.
    #[inline]
    pub fn distance(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length()
    }

    /// Squared distance from `p` to the box; 0 inside.
    #[inline]
    pub fn distance2(&self, p: Vec3) -> f32 {
        let d = (self.min - p).max(p - self.max).max(Vec3::ZERO);
        d.length_squared()
    }

    /// Distance from `p` (inside) to the nearest face; 0 outside.
    #[inline]
    pub fn interior_distance(&self, p: Vec3) -> f32 {
        (p - self.min).min(self.max - p).min_element().max(0.0)
    }

    /// Gap between two boxes: the distance between their closest points.
    pub fn gap(&self, o: &Aabb) -> f32 {
        (self.min - o.max).max(o.min - self.max).max(Vec3::ZERO).length()
    }

    /// Centre (meaningful only for finite boxes).
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Size along each axis.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// Surface area, for the SAH.
    pub fn area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// The eight corners.
    pub fn corners(&self) -> [Vec3; 8] {
        let (a, b) = (self.min, self.max);
        std::array::from_fn(|i| {
            Vec3::new(
                if i & 1 == 0 { a.x } else { b.x },
                if i & 2 == 0 { a.y } else { b.y },
                if i & 4 == 0 { a.z } else { b.z },
            )
        })
    }
}
