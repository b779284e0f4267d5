//! Nearest neighbours by a full scan of a packed signature matrix.
//!
//! [`Packed`] holds, for one signature and one width n, every comparable row's signature vector
//! back to back (rows × n f64, row-major) with its id and its count of leading zero modes.
//! [`Packed::nearest`] computes the distance to every row (O(rows·n) flops, one pass over
//! rows·n·8 bytes: 16 MB for 100,000 rows at n = 20) and keeps the `top` smallest by a partial
//! selection (O(rows)) and a sort of those (O(top log top)). An exact scan needs no index
//! structure and no tuning, and at this size costs a few milliseconds; past millions of rows see
//! the crate docs on moving to an approximate index.

use crate::signature::{Signature, SignatureError};

/// One signature for every comparable row of an index, ready to scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Packed {
    pub signature: Signature,
    /// Eigenvalues per row (n).
    pub width: usize,
    /// Row ids, in the order of `values`.
    pub ids: Vec<i64>,
    /// rows × width signature values, row-major.
    pub values: Vec<f64>,
    /// Leading zero modes per row.
    pub zeros: Vec<u8>,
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
        })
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
            zeros: Vec::new(),
        }
    }

    /// Appends a row from the first `width` of its eigenvalues. Errors for a spectrum the
    /// signature cannot take (too short, non-finite, all zero).
    pub fn push(
        &mut self,
        id: i64,
        eigenvalues: &[f64],
        area: f64,
    ) -> Result<(), SignatureError> {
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
            Ok(z) => {
                self.ids.push(id);
                self.zeros.push(z.min(u8::MAX as usize) as u8);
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

    /// The `top` rows nearest to `query`, nearest first (ties by id).
    pub fn nearest(&self, query: &QuerySignature, top: usize) -> Vec<Hit> {
        assert_eq!(query.signature, self.signature, "signatures differ");
        assert_eq!(query.values.len(), self.width, "widths differ");
        if self.width == 0 || top == 0 {
            return Vec::new();
        }
        let s = self.signature;
        let mut all: Vec<Hit> = self
            .values
            .chunks_exact(self.width)
            .zip(&self.ids)
            .zip(&self.zeros)
            .map(|((row, &id), &z)| Hit {
                id,
                distance: s.distance(&query.values, query.zeros, row, z as usize),
            })
            .collect();
        let order = |a: &Hit, b: &Hit| a.distance.total_cmp(&b.distance).then(a.id.cmp(&b.id));
        if top < all.len() {
            all.select_nth_unstable_by(top, order);
            all.truncate(top);
        }
        all.sort_by(order);
        all
    }

    /// The ids as little-endian i64 bytes (the packed cache's storage).
    pub fn ids_bytes(&self) -> Vec<u8> {
        self.ids.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    /// The values as little-endian f64 bytes (the packed cache's storage).
    pub fn values_bytes(&self) -> Vec<u8> {
        f64_bytes(&self.values)
    }

    /// Rebuilds a matrix from [`Packed::ids_bytes`] and [`Packed::values_bytes`]; `None` when the
    /// lengths do not agree. Zero modes are read back from the NaNs of the log signature.
    pub fn from_bytes(signature: Signature, width: usize, ids: &[u8], values: &[u8]) -> Option<Self> {
        if width == 0 || ids.len() % 8 != 0 || values.len() != ids.len() * width {
            return None;
        }
        let ids: Vec<i64> = ids
            .chunks_exact(8)
            .map(|b| i64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect();
        let values = f64_values(values)?;
        let zeros = values
            .chunks_exact(width)
            .map(|row| row.iter().take_while(|v| v.is_nan()).count().min(255) as u8)
            .collect();
        Some(Packed {
            signature,
            width,
            ids,
            values,
            zeros,
        })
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
            p.push(100 + i, &spectrum(1.0, i as f64 * 0.01), 1.0).unwrap();
        }
        let q = QuerySignature::new(Signature::Raw, &spectrum(1.0, 0.204), None).unwrap();
        let hits = p.nearest(&q, 3);
        assert_eq!(hits.iter().map(|h| h.id).collect::<Vec<_>>(), [120, 121, 119]);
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
    fn bytes_round_trip() {
        let mut p = Packed::new(Signature::Log, 20);
        let mut l = spectrum(2.0, 0.1);
        l[0] = 0.0;
        p.push(5, &l, 1.0).unwrap();
        p.push(9, &spectrum(3.0, 0.2), 1.0).unwrap();
        let back = Packed::from_bytes(Signature::Log, 20, &p.ids_bytes(), &p.values_bytes()).unwrap();
        assert_eq!(back.ids, p.ids);
        assert_eq!(back.zeros, [1, 0]);
        assert!(Packed::from_bytes(Signature::Log, 20, &p.ids_bytes(), &[0; 7]).is_none());
    }
}
