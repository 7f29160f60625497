//! The reference: every child of the union, offered in order. The BVH and
//! the KD-tree are tested against it.

use super::{Children, Counters, Gather, Sample};

/// Offers every one of the `count` children, in order.
pub(super) fn query<S: Sample, G: Gather<S>, K: Children<S>>(kids: &K, count: u32, c: &mut Counters, g: &mut G) {
    for j in 0..count {
        let (d, s) = kids.value(j, c);
        g.offer(d, j, s);
    }
}

#[cfg(test)]
mod tests {
    use crate::accel::AccelKind;
    use crate::accel::Counters;
    use crate::compile::CompileLimits;
    use crate::field::CompiledSdf;
    use crate::material::Material;
    use crate::sdf::Sdf;
    use glam::Vec3;

    #[test]
    fn naive_builds_nothing_and_matches_the_loop() {
        let spheres: Vec<Sdf> = (0..20)
            .map(|i| Sdf::sphere(0.3).translate(Vec3::new(i as f32, 0.0, 0.0)))
            .collect();
        let sdf = Sdf::union(spheres);
        let s = CompiledSdf::with(
            &sdf,
            vec![Material::default()],
            AccelKind::Naive,
            CompileLimits::default(),
        )
        .unwrap();
        assert!(s.accels.unions.is_empty());
        assert!(s.nodes.iter().all(|n| n.accel == crate::compile::NO_ACCEL));
        let mut c = Counters::default();
        let d = s.distance(Vec3::new(5.0, 1.0, 0.0), &mut c);
        assert!((d - 0.7).abs() < 1e-6, "{d}");
        assert_eq!(c.evals, 20);
        assert_eq!(c.visits, 0);
    }
}
