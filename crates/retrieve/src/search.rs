//! Nearest neighbours by a full scan of a signature matrix.
//!
//! [`Packed`] holds, for one signature and one width n, every comparable row's signature vector
//! back to back (rows × n f64, row-major) with its id. [`Nearest`] scans such rows, in one slice
//! or chunk by chunk as they are read from the file, computing the distance to each (O(rows·n)
//! flops over rows·n·8 bytes: 16 MB for 100,000 rows at n = 20) and keeping the `top` smallest in
//! a bounded max-heap (O(rows·log top)). Chunks keep the memory touched small: on a cold process a
//! fresh 16 MB buffer costs more in page faults than the scan itself. An exact scan needs no index
//! structure and no tuning; past millions of rows see the crate docs on an approximate index.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::signature::{Signature, SignatureError};

/// One signature for every comparable row of an index, in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    pub signature: Signature,
    /// Eigenvalues per row (n).
    pub width: usize,
    /// Row ids, in the order of `values`.
    pub ids: Vec<i64>,
    /// rows × width signature values, row-major (log: NaN for a zero mode).
    pub values: Vec<f64>,
}

/// One row near the query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub id: i64,
    pub distance: f64,
}

/// A query's signature, made once and compared with every row.
#[derive(Debug, Clone, PartialEq)]
pub struct QuerySignature {
    pub signature: Signature,
    pub values: Vec<f64>,
    pub zeros: usize,
    /// Per eigenvalue, the weight of its term ([`Signature::weighted_distance`]), if any.
    pub weights: Option<Vec<f64>>,
}

impl QuerySignature {
    /// The signature of the first `eigenvalues.len()` eigenvalues of the query.
    pub fn new(
        signature: Signature,
        eigenvalues: &[f64],
        area: Option<f64>,
    ) -> Result<Self, SignatureError> {
        let mut values = vec![0.0; eigenvalues.len()];
        let zeros = signature.transform(eigenvalues, area, &mut values)?;
        Ok(QuerySignature {
            signature,
            values,
            zeros,
            weights: None,
        })
    }
}

/// A row position and its distance, ordered by (distance, position).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry(f64, usize);

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

/// The `top` rows nearest to a query among those scanned so far.
pub struct Nearest<'q> {
    query: &'q QuerySignature,
    top: usize,
    heap: BinaryHeap<Entry>,
}

impl<'q> Nearest<'q> {
    pub fn new(query: &'q QuerySignature, top: usize) -> Self {
        Nearest {
            query,
            top,
            heap: BinaryHeap::with_capacity(top + 1),
        }
    }

    /// Scans consecutive rows (`values`: rows × the query's width) whose first has position
    /// `first`. A row's zero modes are its leading NaNs (log signature).
    pub fn scan(&mut self, values: &[f64], first: usize) {
        let (q, width) = (&self.query.values, self.query.values.len());
        if width == 0 || self.top == 0 {
            return;
        }
        let s = self.query.signature;
        for (i, row) in values.chunks_exact(width).enumerate() {
            let zeros = row.iter().take_while(|v| v.is_nan()).count();
            let weights = self.query.weights.as_deref();
            let e = Entry(
                s.weighted_distance(q, self.query.zeros, row, zeros, weights),
                first + i,
            );
            if self.heap.len() < self.top {
                self.heap.push(e);
            } else if self.heap.peek().is_some_and(|worst| e < *worst) {
                self.heap.pop();
                self.heap.push(e);
            }
        }
    }

    /// (position, distance), nearest first (ties by position).
    pub fn into_sorted(self) -> Vec<(usize, f64)> {
        self.heap
            .into_sorted_vec()
            .into_iter()
            .map(|Entry(d, i)| (i, d))
            .collect()
    }
}

impl Packed {
    /// An empty matrix of `width` columns.
    pub fn new(signature: Signature, width: usize) -> Self {
        Packed {
            signature,
            width,
            ids: Vec::new(),
            values: Vec::new(),
        }
    }

    /// Appends a row from the first `width` of its eigenvalues. Errors for a spectrum the
    /// signature cannot take (too short, non-finite, all zero).
    pub fn push(&mut self, id: i64, eigenvalues: &[f64], area: f64) -> Result<(), SignatureError> {
        if eigenvalues.len() < self.width {
            return Err(SignatureError::TooShort {
                found: eigenvalues.len(),
                needed: self.width,
            });
        }
        let start = self.values.len();
        self.values.resize(start + self.width, 0.0);
        match self.signature.transform(
            &eigenvalues[..self.width],
            Some(area),
            &mut self.values[start..],
        ) {
            Ok(_) => {
                self.ids.push(id);
                Ok(())
            }
            Err(e) => {
                self.values.truncate(start);
                Err(e)
            }
        }
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The `top` rows nearest to `query`, nearest first (ties by position).
    pub fn nearest(&self, query: &QuerySignature, top: usize) -> Vec<Hit> {
        assert_eq!(query.signature, self.signature, "signatures differ");
        assert_eq!(query.values.len(), self.width, "widths differ");
        let mut nearest = Nearest::new(query, top);
        nearest.scan(&self.values, 0);
        nearest
            .into_sorted()
            .into_iter()
            .map(|(i, distance)| Hit {
                id: self.ids[i],
                distance,
            })
            .collect()
    }

    /// The ids as little-endian i64 bytes (the packed cache's storage).
    pub fn ids_bytes(&self) -> Vec<u8> {
        self.ids.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// The values as little-endian f64 bytes (the packed cache's storage).
    pub fn values_bytes(&self) -> Vec<u8> {
        f64_bytes(&self.values)
    }
}

/// f64s as little-endian bytes.
pub fn f64_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Little-endian bytes as f64s; `None` unless the length is a multiple of 8.
pub fn f64_values(bytes: &[u8]) -> Option<Vec<f64>> {
    (bytes.len() % 8 == 0).then(|| {
        bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spectrum(scale: f64, wobble: f64) -> Vec<f64> {
        (1..=20)
            .map(|n| scale * (n as f64 + wobble * (n as f64 * 0.7).sin()))
            .collect()
    }

    #[test]
    fn nearest_ranks_by_distance_and_keeps_top() {
        let mut p = Packed::new(Signature::Raw, 20);
        for i in 0..50 {
            p.push(100 + i, &spectrum(1.0, i as f64 * 0.01), 1.0)
                .unwrap();
        }
        let q = QuerySignature::new(Signature::Raw, &spectrum(1.0, 0.204), None).unwrap();
        let hits = p.nearest(&q, 3);
        assert_eq!(
            hits.iter().map(|h| h.id).collect::<Vec<_>>(),
            [120, 121, 119]
        );
        assert!(hits.windows(2).all(|w| w[0].distance <= w[1].distance));
        assert_eq!(p.nearest(&q, 500).len(), 50);
        // The same ranking as distances computed one by one.
        let mut brute: Vec<(f64, i64)> = (0..50)
            .map(|i| {
                let r = QuerySignature::new(Signature::Raw, &spectrum(1.0, i as f64 * 0.01), None)
                    .unwrap();
                (Signature::Raw.distance(&q.values, 0, &r.values, 0), 100 + i)
            })
            .collect();
        brute.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert_eq!(hits[0].distance, brute[0].0);
    }

    #[test]
    fn log_signature_finds_a_scaled_copy() {
        let mut p = Packed::new(Signature::Log, 20);
        for i in 0..20 {
            let mut l = spectrum(1.0, i as f64 * 0.03);
            l[0] = 0.0; // closed
            p.push(i, &l, 1.0).unwrap();
        }
        let mut q = spectrum(250.0, 7.0 * 0.03);
        q[0] = 3.0; // a predicted union: small but not zero
        let q = QuerySignature::new(Signature::Log, &q, None).unwrap();
        let hits = p.nearest(&q, 1);
        assert_eq!(hits[0].id, 7);
        assert!(hits[0].distance < 1e-12);
    }

    #[test]
    fn chunked_scans_equal_one_scan() {
        let mut p = Packed::new(Signature::Log, 20);
        for i in 0..97 {
            let mut l = spectrum(1.0 + 0.01 * i as f64, (i % 13) as f64 * 0.02);
            if i % 2 == 0 {
                l[0] = 0.0;
            }
            p.push(i, &l, 1.0).unwrap();
        }
        let q = QuerySignature::new(Signature::Log, &spectrum(3.0, 0.13), None).unwrap();
        let whole = p.nearest(&q, 7);
        let mut chunked = Nearest::new(&q, 7);
        for (c, chunk) in p.values.chunks(20 * 10).enumerate() {
            chunked.scan(chunk, c * 10);
        }
        let chunked: Vec<Hit> = chunked
            .into_sorted()
            .into_iter()
            .map(|(i, distance)| Hit {
                id: p.ids[i],
                distance,
            })
            .collect();
        assert_eq!(whole, chunked);
        assert_eq!(whole.len(), 7);
        assert!(Nearest::new(&q, 0).into_sorted().is_empty());
    }
}
