//! A fill-reducing ordering of `K = S − σM` for large meshes: the top levels of a nested
//! dissection (breadth-first level separators), AMD within the parts.
//!
//! Approximate minimum degree can cost more than linear time on a surface mesh, while a
//! breadth-first search is linear. So a graph larger than [`PART_LIMIT`] is cut in two by the
//! level set of a breadth-first search from a pseudo-peripheral vertex that splits it most evenly
//! (a level set separates the levels before it from those after it); both sides are ordered the
//! same way, then the separator, which the factorization makes one dense block at the root of
//! the elimination tree. Parts within the limit are ordered by AMD.
//!
//! Why: on irregular meshes (the benchmark caps are Delaunay triangulations of jittered rings;
//! scans are irregular too) and on grids the dissection's factor holds fewer entries than AMD's,
//! so each block solve reads less, and on the largest meshes it also orders faster; its
//! separators make wide supernodes, which the block solve runs faster even where the factor is
//! larger. It is not
//! better everywhere: on ring-structured meshes (`shapes::hemisphere`) AMD's factor is smaller,
//! and at a million unknowns its dense fronts are cheaper. METIS's nested dissection
//! (`METIS_NodeND` through metis-sys) was tried and not kept: a slower numeric factorization, and
//! a global random state that would need a lock across a batch's threads. Measured:
//! `benches/RESULTS.md` (*What changed on 2026-12-24*, and *Tuning measurements behind the
//! solver's constants*).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::amd;
use faer::sparse::SymbolicSparseColMatRef;

/// Graphs with more vertices than this are dissected before AMD: parts of this size are where
/// faer's AMD is still near-linear, and they gave less fill than larger or smaller parts.
/// Measured: `benches/RESULTS.md` (*Tuning measurements behind the solver's constants*).
pub const PART_LIMIT: usize = 20_000;

/// The ordering of a symmetric pattern (both triangles stored) as `(forward, inverse)`: row `i`
/// of the permuted matrix is row `forward[i]` of the original. `None` when AMD fails.
pub fn dissection_amd(
    pattern: SymbolicSparseColMatRef<'_, usize>,
) -> Option<(Vec<usize>, Vec<usize>)> {
    let n = pattern.nrows();
    let mut graph = Graph {
        pattern,
        part_of: vec![0; n],
        seen: vec![0; n],
        level: vec![0; n],
        local: vec![0; n],
        stamps: 0,
        reached: Vec::new(),
        order: Vec::with_capacity(n),
    };
    graph.order_part((0..n).collect())?;
    let forward = graph.order;
    let mut inverse = vec![0; n];
    for (new, &old) in forward.iter().enumerate() {
        inverse[old] = new;
    }
    Some((forward, inverse))
}

struct Graph<'a> {
    pattern: SymbolicSparseColMatRef<'a, usize>,
    /// The stamp of the part a vertex is in.
    part_of: Vec<usize>,
    /// The stamp of the last search that reached a vertex.
    seen: Vec<usize>,
    /// Breadth-first level in the last search.
    level: Vec<usize>,
    /// Index within the part being ordered by AMD.
    local: Vec<usize>,
    /// Stamps handed out so far (parts and searches).
    stamps: usize,
    /// Scratch: the vertices a search reached, in order (its queue).
    reached: Vec<usize>,
    /// The ordering so far (new → old).
    order: Vec<usize>,
}

impl Graph<'_> {
    fn stamp(&mut self) -> usize {
        self.stamps += 1;
        self.stamps
    }

    /// Appends the ordering of `part` (sorted vertices).
    fn order_part(&mut self, part: Vec<usize>) -> Option<()> {
        if part.len() <= PART_LIMIT {
            return self.order_by_amd(&part);
        }
        let stamp = self.stamp();
        for &v in &part {
            self.part_of[v] = stamp;
        }
        // The last vertex reached is a pseudo-peripheral vertex: the root of the levels.
        let (root, first) = self.breadth_first(part[0], stamp);
        if part.iter().any(|&v| self.seen[v] != first) {
            return self.order_components(&part, stamp);
        }
        self.breadth_first(root, stamp);
        let (mut before, mut after, mut separator) = (Vec::new(), Vec::new(), Vec::new());
        let cut = self.balanced_level(&part);
        for &v in &part {
            match self.level[v].cmp(&cut) {
                std::cmp::Ordering::Less => before.push(v),
                std::cmp::Ordering::Equal => separator.push(v),
                std::cmp::Ordering::Greater => after.push(v),
            }
        }
        if before.is_empty() || after.is_empty() {
            return self.order_by_amd(&part);
        }
        drop(part);
        // All three are sorted, as `part` is.
        self.order_part(before)?;
        self.order_part(after)?;
        self.order_by_amd(&separator)
    }

    /// Orders a disconnected part (marked `stamp`) component by component, without recursing
    /// once per component (a scan's thousands of specks): components of at most [`PART_LIMIT`]
    /// vertices are gathered into AMD calls of about that size, larger ones dissected.
    fn order_components(&mut self, part: &[usize], stamp: usize) -> Option<()> {
        let base = self.stamps;
        let mut components = Vec::new();
        for &v in part {
            // Stamps only grow: a vertex reached by a search of this loop is seen above `base`.
            if self.seen[v] <= base {
                let mut component = Vec::new();
                self.breadth_first_into(v, stamp, &mut component);
                component.sort_unstable();
                components.push(component);
            }
        }
        let mut batch = Vec::new();
        for component in components {
            if component.len() > PART_LIMIT {
                self.order_part(component)?;
                continue;
            }
            batch.extend(component);
            if batch.len() >= PART_LIMIT {
                batch.sort_unstable();
                self.order_by_amd(&batch)?;
                batch.clear();
            }
        }
        batch.sort_unstable();
        self.order_by_amd(&batch)
    }

    /// Breadth-first levels from `root` over the part `stamp`; returns the last vertex reached
    /// and the search's stamp (the vertices it reached carry it in `seen`).
    fn breadth_first(&mut self, root: usize, stamp: usize) -> (usize, usize) {
        let mut reached = std::mem::take(&mut self.reached);
        reached.clear();
        let search = self.breadth_first_into(root, stamp, &mut reached);
        let last = *reached.last().expect("the root is reached");
        self.reached = reached;
        (last, search)
    }

    /// [`Graph::breadth_first`], appending the vertices reached, in order, to `reached`; returns
    /// the search's stamp.
    fn breadth_first_into(&mut self, root: usize, stamp: usize, reached: &mut Vec<usize>) -> usize {
        let search = self.stamp();
        let start = reached.len();
        reached.push(root);
        self.seen[root] = search;
        self.level[root] = 0;
        let mut next = start;
        while next < reached.len() {
            let v = reached[next];
            next += 1;
            let level = self.level[v] + 1;
            for u in self.pattern.row_idx_of_col(v) {
                if self.part_of[u] == stamp && self.seen[u] != search {
                    self.seen[u] = search;
                    self.level[u] = level;
                    reached.push(u);
                }
            }
        }
        search
    }

    /// The level set that splits the part most evenly: the smallest whose sides each hold at
    /// least 40 % of the rest, else the one holding the median vertex. The last search reached
    /// every vertex of `part` (a connected part).
    fn balanced_level(&self, part: &[usize]) -> usize {
        let mut count = Vec::new();
        for &v in part {
            let l = self.level[v];
            if l >= count.len() {
                count.resize(l + 1, 0usize);
            }
            count[l] += 1;
        }
        let n: usize = count.iter().sum();
        let (mut below, mut best) = (0, None::<(usize, usize)>);
        let mut median = None;
        for (l, &c) in count.iter().enumerate() {
            let above = n - below - c;
            if 5 * below.min(above) >= 2 * (n - c) && best.is_none_or(|(_, size)| c < size) {
                best = Some((l, c));
            }
            if median.is_none() && 2 * (below + c) >= n {
                median = Some(l);
            }
            below += c;
        }
        best.map(|(l, _)| l).or(median).unwrap_or(0)
    }

    /// Appends `part` (sorted) in AMD order of its induced subgraph.
    fn order_by_amd(&mut self, part: &[usize]) -> Option<()> {
        let m = part.len();
        if m == 0 {
            return Some(());
        }
        let stamp = self.stamp();
        for (i, &v) in part.iter().enumerate() {
            self.part_of[v] = stamp;
            self.local[v] = i;
        }
        let mut col_ptr = Vec::with_capacity(m + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for &v in part {
            // Rows of the parent pattern are sorted, and local indices follow global ones.
            row_idx.extend(
                self.pattern
                    .row_idx_of_col(v)
                    .filter(|&u| self.part_of[u] == stamp)
                    .map(|u| self.local[u]),
            );
            col_ptr.push(row_idx.len());
        }
        let sub = SymbolicSparseColMatRef::new_checked(m, m, &col_ptr, None, &row_idx);
        let (mut forward, mut inverse) = (vec![0usize; m], vec![0usize; m]);
        let mut buffer = MemBuffer::new(amd::order_scratch::<usize>(m, row_idx.len()));
        amd::order(
            &mut forward,
            &mut inverse,
            sub,
            amd::Control::default(),
            MemStack::new(&mut buffer),
        )
        .ok()?;
        self.order.extend(forward.iter().map(|&i| part[i]));
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::{grid_laplacians, Csc};
    use faer::perm::PermRef;
    use faer::sparse::linalg::cholesky::{
        factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
    };
    use faer::Side;

    /// Stored entries of the Cholesky factor under an ordering.
    fn factor_entries(k: &Csc, ordering: SymmetricOrdering<'_, usize>) -> usize {
        factorize_symbolic_cholesky(
            k.symbolic(),
            Side::Lower,
            ordering,
            CholeskySymbolicParams::default(),
        )
        .unwrap()
        .len_val()
    }

    /// The factor's stored entries under the dissection (checked to be a permutation) and
    /// under AMD, for a matrix above the limit.
    fn dissected_and_amd_entries(k: &Csc) -> (usize, usize) {
        assert!(k.nrows() > PART_LIMIT);
        let (forward, inverse) = dissection_amd(k.symbolic()).unwrap();
        let n = forward.len();
        assert!(inverse.len() == n && (0..n).all(|i| forward[i] < n && inverse[forward[i]] == i));
        let perm = PermRef::new_checked(&forward, &inverse, n);
        let dissected = factor_entries(k, SymmetricOrdering::Custom(perm));
        (dissected, factor_entries(k, SymmetricOrdering::Amd))
    }

    /// A connected grid above the limit is dissected into a permutation whose factor is no larger
    /// than AMD's (measured: 1.377M entries against AMD's 1.429M).
    #[test]
    fn a_large_grid_is_dissected_with_no_more_fill_than_amd() {
        let k = grid_laplacians(200, 1, 0.01);
        let (dissected, amd) = dissected_and_amd_entries(&k);
        assert!(dissected <= amd, "{dissected} entries against AMD's {amd}");
    }

    /// Thousands of specks (a scan's debris): ordered component by component without a recursion
    /// per component, with AMD's fill (each speck is a dense 2 × 2 grid).
    #[test]
    fn many_small_components_are_gathered() {
        let k = grid_laplacians(2, 12_000, 0.01);
        let (dissected, amd) = dissected_and_amd_entries(&k);
        assert_eq!(dissected, amd);
    }

    /// Disconnected parts: every vertex ordered once, and the fill stays within 2 % of AMD's
    /// (measured: 777k entries against 770k).
    #[test]
    fn disconnected_graphs_are_ordered_whole() {
        let k = grid_laplacians(110, 3, 0.01);
        assert!(110 * 110 < PART_LIMIT);
        let (dissected, amd) = dissected_and_amd_entries(&k);
        assert!(
            dissected <= amd + amd / 50,
            "{dissected} entries against AMD's {amd}"
        );
    }
}
