//! The structural check of a compiled tree: every index in range and no
//! cycle, for a consumer that reads the arrays as they are (the GPU upload)
//! or a tree that did not come from [`CompiledTree::new`] (edited, decoded).

use super::{CompiledTree, INHERIT};
use crate::op;

impl CompiledTree {
    /// Checks that the tree is well formed: the material table is not
    /// empty, the root and every child link name a node, every op code is
    /// in the op table ([`op::info`]), leaves have no children and operators
    /// have some, child lists lie inside [`CompiledTree::links`], material
    /// and mesh indices are in range, and no node reachable from the root is
    /// its own descendant.
    ///
    /// Returns the nodes reachable from the root, each once, children before
    /// their parents (a post-order), so that a caller can fold a measure up
    /// the tree without recursion. The error says which node is wrong and how,
    /// e.g. `node 4 links to node 57, past the 52 nodes`.
    pub fn check_structure(&self) -> Result<Vec<u32>, String> {
        let nodes = &self.nodes;
        if self.materials.is_empty() {
            return Err("the material table is empty".into());
        }
        if self.root as usize >= nodes.len() {
            return Err(format!("root {} is not one of the {} nodes", self.root, nodes.len()));
        }
        for (i, n) in nodes.iter().enumerate() {
            if n.op == op::MESH && n.params[0] as usize >= self.meshes.len() {
                return Err(format!(
                    "node {i} uses mesh {}, past the {}",
                    n.params[0],
                    self.meshes.len()
                ));
            }
            if op::info(n.op).is_none() {
                return Err(format!("node {i} has an unknown op code {}", n.op));
            }
            let leaf = op::is_leaf(n.op);
            if leaf && n.count != 0 {
                return Err(format!("primitive node {i} has children"));
            }
            if !leaf && n.count == 0 {
                return Err(format!("operator node {i} has no children"));
            }
            if n.first as u64 + n.count as u64 > self.links.len() as u64 {
                return Err(format!("node {i}'s children run past the {} links", self.links.len()));
            }
            if let Some(&c) = self.children(n).iter().find(|&&c| c as usize >= nodes.len()) {
                return Err(format!("node {i} links to node {c}, past the {} nodes", nodes.len()));
            }
            if n.material != INHERIT && n.material as usize >= self.materials.len() {
                return Err(format!(
                    "node {i} uses material {}, past the {} materials",
                    n.material,
                    self.materials.len()
                ));
            }
        }
        self.post_order()
    }

    /// The depth-first walk from the root with cycle detection, without
    /// recursion (a compiled tree can be deep). Every link is in range here.
    fn post_order(&self) -> Result<Vec<u32>, String> {
        // 0: not seen, 1: on the walk's stack, 2: done.
        let mut state = vec![0u8; self.nodes.len()];
        let mut order = Vec::new();
        let mut stack: Vec<(u32, u32)> = vec![(self.root, 0)];
        state[self.root as usize] = 1;
        while let Some(top) = stack.last_mut() {
            let (i, next) = *top;
            let n = &self.nodes[i as usize];
            if next < n.count {
                top.1 += 1;
                let c = self.links[(n.first + next) as usize];
                match state[c as usize] {
                    0 => {
                        state[c as usize] = 1;
                        stack.push((c, 0));
                    }
                    1 => return Err(format!("node {c} is its own descendant")),
                    _ => {}
                }
                continue;
            }
            stack.pop();
            state[i as usize] = 2;
            order.push(i);
        }
        Ok(order)
    }
}

#[cfg(test)]
mod tests {
    use crate::compile::{CompileLimits, CompiledTree};
    use crate::material::Material;
    use crate::op;
    use crate::sdf::Sdf;
    use glam::Vec3;

    /// A sphere and a moved union of two spheres.
    fn tree() -> CompiledTree {
        let s = |r| Sdf::sphere(r);
        let sdf = Sdf::union(vec![s(1.0), Sdf::union(vec![s(0.5), s(0.25)]).translate(Vec3::X)]);
        CompiledTree::new(&sdf, vec![Material::default()], CompileLimits::default()).unwrap()
    }

    #[test]
    fn a_compiled_tree_is_well_formed_and_walked_children_first() {
        let t = tree();
        let order = t.check_structure().unwrap();
        assert_eq!(order.last(), Some(&t.root));
        let mut seen = vec![false; t.nodes.len()];
        for &i in &order {
            assert!(t.children(&t.nodes[i as usize]).iter().all(|&c| seen[c as usize]));
            assert!(!std::mem::replace(&mut seen[i as usize], true), "node {i} twice");
        }
    }

    #[test]
    fn each_defect_is_named() {
        let t = tree();
        let n = t.nodes.len() as u32;
        let (root, first) = (t.root as usize, t.root_node().first as usize);
        let leaf = t.nodes.iter().position(|x| op::is_leaf(x.op)).unwrap();
        let says = |edit: &dyn Fn(&mut CompiledTree), want: String| {
            let mut bad = t.clone();
            edit(&mut bad);
            let e = bad.check_structure().expect_err(&want);
            assert!(e.contains(&want), "{e:?} does not say {want:?}");
        };
        says(&|t| t.materials.clear(), "the material table is empty".into());
        says(&|t| t.root = n, format!("root {n} is not one of the {n} nodes"));
        says(
            &|t| t.links[0] = n + 5,
            format!("links to node {}, past the {n} nodes", n + 5),
        );
        says(&|t| t.nodes[leaf].op = 9999, "has an unknown op code 9999".into());
        says(
            &|t| t.nodes[leaf].count = 1,
            format!("primitive node {leaf} has children"),
        );
        says(
            &|t| t.nodes[root].count = 0,
            format!("operator node {root} has no children"),
        );
        says(&|t| t.nodes[root].first = u32::MAX, "children run past the".into());
        says(
            &|t| t.nodes[leaf].material = 7,
            "uses material 7, past the 1 materials".into(),
        );
        says(
            &|t| t.links[first] = t.root,
            format!("node {root} is its own descendant"),
        );
        let mesh = |t: &mut CompiledTree| {
            t.nodes[leaf].op = op::MESH;
            t.nodes[leaf].params[0] = 3.0;
        };
        says(&mesh, format!("node {leaf} uses mesh 3, past the 0"));
    }
}
