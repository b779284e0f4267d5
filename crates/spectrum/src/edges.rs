//! Undirected edges of a triangle list and how many triangles use each.
//!
//! An edge used once lies on the boundary, twice is manifold, three or more times is non-manifold.
//! Cost O(F log F) (one sort of the 3F half-edges).

/// An undirected edge `[a, b]` with `a < b` and the number of triangles that use it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EdgeUse {
    pub vertices: [usize; 2],
    pub faces: usize,
}

/// Every undirected edge of `triangles`, sorted by vertex pair, with its triangle count.
pub fn edge_uses(triangles: &[[usize; 3]]) -> Vec<EdgeUse> {
    let mut half: Vec<[usize; 2]> = Vec::with_capacity(3 * triangles.len());
    for t in triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            half.push(if a < b { [a, b] } else { [b, a] });
        }
    }
    half.sort_unstable();
    let mut uses: Vec<EdgeUse> = Vec::with_capacity(half.len() / 2 + 1);
    for e in half {
        match uses.last_mut() {
            Some(last) if last.vertices == e => last.faces += 1,
            _ => uses.push(EdgeUse {
                vertices: e,
                faces: 1,
            }),
        }
    }
    uses
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_share_one_edge() {
        let uses = edge_uses(&[[0, 1, 2], [2, 1, 3]]);
        assert_eq!(uses.len(), 5);
        let shared: Vec<_> = uses.iter().filter(|e| e.faces == 2).collect();
        assert_eq!(shared.len(), 1);
        assert_eq!(shared[0].vertices, [1, 2]);
    }
}
