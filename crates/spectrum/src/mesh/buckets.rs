//! Grouping items by a bucket index (a counting sort), in parallel over ranges of the sources, with
//! a result that does not depend on the thread count: within a bucket, items keep the order in
//! which they are emitted.

use std::ops::Range;

use rayon::prelude::*;

/// At most this many parts (threads) group at once: each holds a count per bucket, so the counts
/// take `parts · buckets` words and their prefix pass as many steps.
const MAX_PARTS: usize = 8;

/// Groups what `emit` emits as `(bucket, item)` pairs (buckets below `buckets`): returns `start`
/// (`buckets + 1` offsets) and the items, bucket b's at `items[start[b]..start[b + 1]]` in emission
/// order. `emit(range, out)` emits the pairs of the sources in `range` (a part of `0..sources`),
/// in source order; it is called twice per part (one part per thread: a count, then a scatter), so
/// it must emit the same sequence every time. The order within a bucket is that of one serial
/// pass over all sources, whatever the thread count. Cost O(emitted + parts · buckets), parts at
/// most `MAX_PARTS`.
pub(crate) fn group_by_bucket<T, E>(buckets: usize, sources: usize, emit: E) -> (Vec<usize>, Vec<T>)
where
    T: Copy + Default + Send + Sync,
    E: Fn(Range<usize>, &mut dyn FnMut(usize, T)) + Sync,
{
    let parts = rayon::current_num_threads()
        .min(MAX_PARTS)
        .clamp(1, sources.max(1));
    let bounds: Vec<usize> = (0..=parts).map(|p| p * sources / parts).collect();
    // Per part, the count of each bucket, turned below into the part's first slot in the bucket.
    let mut cursors: Vec<Vec<usize>> = (0..parts)
        .into_par_iter()
        .map(|p| {
            let mut count = vec![0usize; buckets];
            emit(bounds[p]..bounds[p + 1], &mut |b, _| count[b] += 1);
            count
        })
        .collect();
    let mut start = Vec::with_capacity(buckets + 1);
    start.push(0);
    let mut at = 0;
    for b in 0..buckets {
        for cursor in cursors.iter_mut() {
            let count = cursor[b];
            cursor[b] = at;
            at += count;
        }
        start.push(at);
    }
    let mut items = vec![T::default(); at];
    let out = Scatter(items.as_mut_ptr(), items.len());
    cursors
        .into_par_iter()
        .enumerate()
        .for_each(|(p, mut cursor)| {
            emit(bounds[p]..bounds[p + 1], &mut |b, item| {
                // SAFETY: part p's slots in bucket b are cursor[b] (as counted) onwards, below the
                // next part's first slot there; no two (part, bucket) pairs share a slot.
                unsafe { out.write(cursor[b], item) };
                cursor[b] += 1;
            });
        });
    (start, items)
}

/// A slice written from several threads at disjoint indices ([`group_by_bucket`]).
struct Scatter<T>(*mut T, usize);

// SAFETY: each index is written by one thread only (the caller's promise in `write`), and the
// buffer outlives the scatter.
unsafe impl<T: Send> Sync for Scatter<T> {}

impl<T> Scatter<T> {
    /// # Safety
    /// No other thread writes or reads index `i` while the scatter lasts.
    unsafe fn write(&self, i: usize, value: T) {
        assert!(i < self.1, "scatter index {i} out of {}", self.1);
        unsafe { self.0.add(i).write(value) };
    }
}

/// `[0, x0, x0 + x1, ...]`.
pub(crate) fn prefix_sums(counts: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut out = vec![0usize];
    for c in counts {
        out.push(out[out.len() - 1] + c);
    }
    out
}

/// `f` of every item of `parts`, concatenated in order (filled in parallel, part by part).
pub(crate) fn concat_map<S, T, F>(parts: &[&[S]], f: F) -> Vec<T>
where
    S: Sync,
    T: Copy + Default + Send,
    F: Fn(&S) -> T + Sync,
{
    let mut out = vec![T::default(); parts.iter().map(|p| p.len()).sum()];
    split_by(&mut out, parts.iter().map(|p| p.len()))
        .into_par_iter()
        .zip(parts)
        .for_each(|(out, part)| {
            for (o, s) in out.iter_mut().zip(part.iter()) {
                *o = f(s);
            }
        });
    out
}

/// Splits `items` into consecutive mutable slices of the given lengths (which sum to at most
/// `items.len()`).
pub(crate) fn split_by<T>(items: &mut [T], lengths: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    let mut rest = items;
    for len in lengths {
        let (head, tail) = rest.split_at_mut(len);
        out.push(head);
        rest = tail;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_keep_emission_order_at_any_thread_count() {
        let keys: Vec<usize> = (0..1000).map(|i| (i * 37 + 11) % 53).collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    group_by_bucket(53, keys.len(), |range, out| {
                        for i in range {
                            out(keys[i], i);
                        }
                    })
                })
        };
        let (start, items) = run(1);
        for b in 0..53 {
            let want: Vec<usize> = (0..1000).filter(|&i| keys[i] == b).collect();
            assert_eq!(&items[start[b]..start[b + 1]], &want[..]);
        }
        assert_eq!(run(3), (start, items));
    }

    #[test]
    fn sources_may_emit_several_items_or_none() {
        // Source i emits (i mod 7, 2i) and, when i is even, (i mod 5, 2i + 1); more threads than
        // sources leaves parts empty.
        let emit = |range: Range<usize>, out: &mut dyn FnMut(usize, usize)| {
            for i in range {
                out(i % 7, 2 * i);
                if i % 2 == 0 {
                    out(i % 5, 2 * i + 1);
                }
            }
        };
        let run = |threads: usize, sources: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| group_by_bucket(7, sources, emit))
        };
        let mut serial = Vec::new();
        emit(0..100, &mut |b, item| serial.push((b, item)));
        let (start, items) = run(1, 100);
        for b in 0..7 {
            let want: Vec<usize> = serial.iter().filter(|e| e.0 == b).map(|e| e.1).collect();
            assert_eq!(&items[start[b]..start[b + 1]], &want[..]);
        }
        for threads in [2, 3, 8] {
            assert_eq!(run(threads, 100), (start.clone(), items.clone()));
        }
        assert_eq!(run(8, 3), run(1, 3));
        assert_eq!(run(2, 0), (vec![0; 8], vec![]));
    }
}
