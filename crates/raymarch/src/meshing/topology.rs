//! A cell's surface pieces, by the corners' signs: which of its twelve
//! edges belong to the same piece (one vertex each). This is the part that
//! makes the mesh a manifold.
//!
//! On each face of a cell the edges whose ends differ in sign come in
//! pairs: two of them on an ordinary face, four on an ambiguous one (the
//! two inside corners on one diagonal). Every such edge lies on two faces,
//! so pairing them face by face links them into cycles, the polygons of
//! marching cubes, and each cycle gets one vertex. Dual contouring then
//! makes one quad per sign-changing edge, from the vertices of the four
//! cells around it that own the edge.
//!
//! The pairing on a face depends on the face alone (both cells sharing it
//! pair alike), so the edges of the mesh match. An ambiguous face is paired
//! around its inside corners ([`Rule::Inside`]) unless that would join both
//! pairs into one cycle on both sides of the face, which would give one mesh
//! edge four triangles: then it is paired around its outside corners
//! ([`Rule::Outside`]). With every other face paired around its inside
//! corners, a cell joins the two pairs of a face only when the inside
//! corners of that face's diagonal connect through the far side of the cell
//! ([`joins`]), and this happens on at most one face of a cell, so switching
//! a face only ever splits a cycle. Hence every edge of the mesh has two
//! triangles and every vertex one fan. `tests/mod.rs` checks the pieces for
//! every mask and rule, the switching case itself, and the whole mesh on
//! random shapes thinner than a cell.

use glam::IVec3;

/// How the four sign-changing edges of an ambiguous face pair up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// Around the inside corners: the inside corners are separated on the face.
    Inside,
    /// Around the outside corners: the inside corners connect across the face.
    Outside,
}

/// Corner `k` of a cell (bit 0: x, bit 1: y, bit 2: z), as an offset.
#[inline]
pub fn corner(k: usize) -> IVec3 {
    IVec3::new((k & 1) as i32, ((k >> 1) & 1) as i32, ((k >> 2) & 1) as i32)
}

/// The two corners of edge `e`: edge `4a + j` runs along axis `a`, at the
/// other two axes' (in cyclic order) bits of `j`.
#[inline]
pub fn edge_corners(e: usize) -> (usize, usize) {
    let a = e / 4;
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    let k = ((e & 1) << u) | (((e >> 1) & 1) << v);
    (k, k | (1 << a))
}

/// The edge along axis `a` at bits `bu` and `bv` of the two other axes (in
/// cyclic order): the cell's edge that starts `bu`, `bv` steps above its lowest corner.
#[inline]
pub fn edge_at(a: usize, bu: usize, bv: usize) -> usize {
    4 * a + bu + 2 * bv
}

/// Face `2a + s` of a cell: the side `s` (0 low, 1 high) across axis `a`.
/// Its four edges, in order around it.
pub fn face_edges(f: usize) -> [usize; 4] {
    let (a, s) = (f / 2, f % 2);
    let (u, v) = ((a + 1) % 3, (a + 2) % 3);
    // edges along u lie at (a = s, v = 0 / 1); along v at (a = s, u = 0 / 1).
    let along = |axis: usize, bits: [(usize, usize); 2]| -> usize {
        // bits: (axis index, bit) of the two fixed axes
        let (p, q) = ((axis + 1) % 3, (axis + 2) % 3);
        let bit = |x: usize| bits.iter().find(|b| b.0 == x).map(|b| b.1).unwrap_or(0);
        4 * axis + bit(p) + 2 * bit(q)
    };
    [
        along(u, [(a, s), (v, 0)]),
        along(v, [(a, s), (u, 1)]),
        along(u, [(a, s), (v, 1)]),
        along(v, [(a, s), (u, 0)]),
    ]
}

/// The surface pieces of a cell with inside-corner mask `mask` (bit `k`
/// set: corner `k` is inside) and the rule of each face: for each edge the
/// piece it belongs to (or `NONE`), and the number of pieces (at most 4).
pub fn pieces(mask: u8, rules: [Rule; 6]) -> ([u8; 12], usize) {
    let inside = |k: usize| mask >> k & 1 == 1;
    let crosses = |e: usize| {
        let (a, b) = edge_corners(e);
        inside(a) != inside(b)
    };
    // Each sign-changing edge gets one partner per face it lies on.
    let mut partner = [[NONE; 2]; 12];
    let mut link = |a: usize, b: usize| {
        for (x, y) in [(a, b), (b, a)] {
            let slot = if partner[x][0] == NONE { 0 } else { 1 };
            partner[x][slot] = y as u8;
        }
    };
    for (f, &rule) in rules.iter().enumerate() {
        let ring = face_edges(f);
        let mut on = [0usize; 4];
        let mut count = 0;
        for &e in &ring {
            if crosses(e) {
                on[count] = e;
                count += 1;
            }
        }
        match count {
            2 => link(on[0], on[1]),
            4 => {
                // Consecutive edges of the ring share a corner: pair the two
                // ring neighbours that meet at a corner of the wanted sign.
                let shared = |e: usize, g: usize| {
                    let (a, b) = edge_corners(e);
                    let (c, d) = edge_corners(g);
                    if a == c || a == d {
                        a
                    } else {
                        b
                    }
                };
                let want_inside = rule == Rule::Inside;
                if inside(shared(ring[0], ring[1])) == want_inside {
                    link(ring[0], ring[1]);
                    link(ring[2], ring[3]);
                } else {
                    link(ring[1], ring[2]);
                    link(ring[3], ring[0]);
                }
            }
            _ => {}
        }
    }
    let mut piece = [NONE; 12];
    let mut n = 0;
    for start in 0..12 {
        if piece[start] != NONE || partner[start][0] == NONE {
            continue;
        }
        let (mut prev, mut e) = (NONE as usize, start);
        loop {
            piece[e] = n as u8;
            let p = partner[e];
            let next = if p[0] as usize != prev {
                p[0] as usize
            } else {
                p[1] as usize
            };
            prev = e;
            e = next;
            if e == start {
                break;
            }
        }
        n += 1;
    }
    (piece, n)
}

/// No piece / no partner.
pub const NONE: u8 = u8::MAX;

/// Whether a cell joins both pairs of an ambiguous face into one cycle when
/// every face is paired around its inside corners: the face's inside
/// diagonal `(p, q)` connects through the far side, `d` being the step from
/// the face into the cell, `r` and `t` its outside diagonal.
pub fn joins(inside: impl Fn(IVec3) -> bool, p: IVec3, q: IVec3, r: IVec3, t: IVec3, d: IVec3) -> bool {
    inside(p + d) && inside(q + d) && (inside(r + d) || inside(t + d))
}

/// The rule of face `f` of the cell at `cell`, from the signs of the
/// lattice points around (`inside` takes lattice coordinates; it is asked
/// for points up to one step beyond the cell only when the face is ambiguous).
pub fn face_rule(inside: impl Fn(IVec3) -> bool, cell: IVec3, mask: u8, f: usize) -> Rule {
    let (a, s) = (f / 2, f % 2);
    let mut ks = [0usize; 4];
    for (i, k) in (0..8).filter(|k| (k >> a) & 1 == s).enumerate() {
        ks[i] = k;
    }
    // ks in binary order: 0 and 3 are one diagonal, 1 and 2 the other.
    let is_in = |k: usize| mask >> k & 1 == 1;
    let (i0, i1, i2, i3) = (is_in(ks[0]), is_in(ks[1]), is_in(ks[2]), is_in(ks[3]));
    let ambiguous = i0 == i3 && i1 == i2 && i0 != i1;
    if !ambiguous {
        return Rule::Inside;
    }
    let at = |k: usize| cell + corner(k);
    let (p, q, r, t) = if i0 {
        (at(ks[0]), at(ks[3]), at(ks[1]), at(ks[2]))
    } else {
        (at(ks[1]), at(ks[2]), at(ks[0]), at(ks[3]))
    };
    let mut step = IVec3::ZERO;
    step[a] = if s == 0 { 1 } else { -1 };
    if joins(&inside, p, q, r, t, step) && joins(&inside, p, q, r, t, -step) {
        Rule::Outside
    } else {
        Rule::Inside
    }
}
