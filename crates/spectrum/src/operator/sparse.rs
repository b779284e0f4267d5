//! Compressed sparse column assembly from (row, col, value) triplets.
//!
//! Duplicates are summed; explicit zeros are kept, so matrices assembled from the same faces share one
//! pattern. Cost O(nnz) (counting sort by column, then a short insertion sort inside each column).

use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// A square sparse matrix in compressed sparse column form, f64 values, usize indices.
pub type Csc = SparseColMat<usize, f64>;

/// Collects triplets and compresses them into a [`Csc`].
#[derive(Debug, Clone)]
pub struct TripletBuilder {
    n: usize,
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl TripletBuilder {
    /// A builder for an `n × n` matrix expecting about `capacity` triplets.
    pub fn new(n: usize, capacity: usize) -> Self {
        Self {
            n,
            rows: Vec::with_capacity(capacity),
            cols: Vec::with_capacity(capacity),
            vals: Vec::with_capacity(capacity),
        }
    }

    /// Adds `value` at `(row, col)`.
    #[inline]
    pub fn push(&mut self, row: usize, col: usize, value: f64) {
        debug_assert!(row < self.n && col < self.n);
        self.rows.push(row);
        self.cols.push(col);
        self.vals.push(value);
    }

    /// Adds `value` at `(a, b)` and `(b, a)`.
    #[inline]
    pub fn push_symmetric(&mut self, a: usize, b: usize, value: f64) {
        self.push(a, b, value);
        self.push(b, a, value);
    }

    /// Sums duplicates and returns the compressed matrix with sorted row indices.
    pub fn build(self) -> Csc {
        let n = self.n;
        // Counting sort of the triplets by column.
        let mut start = vec![0usize; n + 1];
        for &c in &self.cols {
            start[c + 1] += 1;
        }
        for c in 0..n {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut order = vec![0usize; self.vals.len()];
        for (t, &c) in self.cols.iter().enumerate() {
            order[next[c]] = t;
            next[c] += 1;
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(self.vals.len());
        let mut values = Vec::with_capacity(self.vals.len());
        let mut column: Vec<(usize, f64)> = Vec::new();
        col_ptr.push(0);
        for c in 0..n {
            column.clear();
            column.extend(
                order[start[c]..start[c + 1]]
                    .iter()
                    .map(|&t| (self.rows[t], self.vals[t])),
            );
            column.sort_unstable_by_key(|&(r, _)| r);
            let mut i = 0;
            while i < column.len() {
                let (r, mut v) = column[i];
                i += 1;
                while i < column.len() && column[i].0 == r {
                    v += column[i].1;
                    i += 1;
                }
                row_idx.push(r);
                values.push(v);
            }
            col_ptr.push(row_idx.len());
        }
        let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        SparseColMat::new(symbolic, values)
    }
}

/// The `n × n` matrix with the given compressed columns (row indices sorted within each column).
pub fn from_compressed(
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
) -> Csc {
    let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    SparseColMat::new(symbolic, values)
}

/// The principal submatrix `A[keep, keep]`, where `new_index[i]` is `Some(j)` for the kept rows and
/// columns (renumbered `j`, increasing with i) and `None` for the dropped ones. Cost O(nnz).
pub fn principal_submatrix(a: &Csc, new_index: &[Option<usize>], new_n: usize) -> Csc {
    // `new_index` is increasing where defined, so rows stay sorted and distinct: a filter.
    let a = a.as_ref();
    let mut col_ptr = Vec::with_capacity(new_n + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::with_capacity(a.compute_nnz());
    let mut values = Vec::with_capacity(a.compute_nnz());
    for c in 0..a.ncols() {
        if new_index[c].is_none() {
            continue;
        }
        for (&r, &v) in a.row_idx_of_col_raw(c).iter().zip(a.val_of_col(c)) {
            if let Some(rj) = new_index[r] {
                row_idx.push(rj);
                values.push(v);
            }
        }
        col_ptr.push(row_idx.len());
    }
    from_compressed(new_n, col_ptr, row_idx, values)
}

/// `a + alpha * b` for two matrices of the same size.
pub fn add_scaled(a: &Csc, alpha: f64, b: &Csc) -> Csc {
    let (a, b) = (a.as_ref(), b.as_ref());
    let mut builder = TripletBuilder::new(a.nrows(), a.compute_nnz() + b.compute_nnz());
    for c in 0..a.ncols() {
        for (&r, &v) in a.row_idx_of_col_raw(c).iter().zip(a.val_of_col(c)) {
            builder.push(r, c, v);
        }
        for (&r, &v) in b.row_idx_of_col_raw(c).iter().zip(b.val_of_col(c)) {
            builder.push(r, c, alpha * v);
        }
    }
    builder.build()
}

/// `a + diag(d)`.
pub fn add_diagonal(a: &Csc, d: &[f64]) -> Csc {
    let a = a.as_ref();
    let mut col_ptr = Vec::with_capacity(a.ncols() + 1);
    col_ptr.push(0usize);
    let mut row_idx = Vec::with_capacity(a.compute_nnz() + d.len());
    let mut values = Vec::with_capacity(a.compute_nnz() + d.len());
    for c in 0..a.ncols() {
        let mut pending = true;
        for (&r, &v) in a.row_idx_of_col_raw(c).iter().zip(a.val_of_col(c)) {
            if pending && r >= c {
                pending = false;
                if r > c {
                    row_idx.push(c);
                    values.push(d[c]);
                } else {
                    row_idx.push(r);
                    values.push(v + d[c]);
                    continue;
                }
            }
            row_idx.push(r);
            values.push(v);
        }
        if pending {
            row_idx.push(c);
            values.push(d[c]);
        }
        col_ptr.push(row_idx.len());
    }
    from_compressed(a.nrows(), col_ptr, row_idx, values)
}

/// `copies` disjoint m × m grid Laplacians (5-point stencil) plus `shift` on the diagonal:
/// symmetric positive definite test matrices with wide separators.
#[cfg(test)]
pub(crate) fn grid_laplacians(m: usize, copies: usize, shift: f64) -> Csc {
    let n = m * m;
    let mut t = TripletBuilder::new(n * copies, 5 * n * copies);
    for c in 0..copies {
        for y in 0..m {
            for x in 0..m {
                let i = c * n + y * m + x;
                t.push(i, i, 4.0 + shift);
                if x + 1 < m {
                    t.push_symmetric(i, i + 1, -1.0);
                }
                if y + 1 < m {
                    t.push_symmetric(i, i + m, -1.0);
                }
            }
        }
    }
    t.build()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_are_summed_and_rows_sorted() {
        let mut b = TripletBuilder::new(3, 8);
        b.push(2, 0, 1.0);
        b.push(0, 0, 2.0);
        b.push(2, 0, 3.0);
        b.push_symmetric(1, 2, -1.0);
        let m = b.build();
        let m = m.as_ref();
        assert_eq!(m.row_idx_of_col_raw(0), &[0, 2]);
        assert_eq!(m.val_of_col(0), &[2.0, 4.0]);
        assert_eq!(m.row_idx_of_col_raw(1), &[2]);
        assert_eq!(m.row_idx_of_col_raw(2), &[1]);
    }

    #[test]
    fn submatrix_and_sums() {
        let mut b = TripletBuilder::new(3, 9);
        for i in 0..3 {
            for j in 0..3 {
                b.push(i, j, (10 * i + j) as f64);
            }
        }
        let m = b.build();
        let sub = principal_submatrix(&m, &[Some(0), None, Some(1)], 2);
        assert_eq!(sub.as_ref().val_of_col(1), &[2.0, 22.0]);
        let d = add_diagonal(&sub, &[1.0, 1.0]);
        assert_eq!(d.as_ref().val_of_col(0), &[1.0, 20.0]);
        let s = add_scaled(&sub, -2.0, &sub);
        assert_eq!(s.as_ref().val_of_col(1), &[-2.0, -22.0]);
        // Columns without a diagonal entry: before the first row, between rows, after the last.
        let mut b = TripletBuilder::new(3, 4);
        b.push(1, 0, 5.0);
        b.push(0, 1, 6.0);
        b.push(2, 1, 7.0);
        b.push(0, 2, 8.0);
        let d = add_diagonal(&b.build(), &[1.0, 2.0, 3.0]);
        let d = d.as_ref();
        assert_eq!(d.row_idx_of_col_raw(0), &[0, 1]);
        assert_eq!(d.val_of_col(0), &[1.0, 5.0]);
        assert_eq!(d.row_idx_of_col_raw(1), &[0, 1, 2]);
        assert_eq!(d.val_of_col(1), &[6.0, 2.0, 7.0]);
        assert_eq!(d.row_idx_of_col_raw(2), &[0, 2]);
        assert_eq!(d.val_of_col(2), &[8.0, 3.0]);
    }
}
