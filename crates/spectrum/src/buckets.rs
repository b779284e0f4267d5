//! Grouping items by a bucket index (a counting sort), in parallel over ranges of buckets, with a
//! result that does not depend on the thread count: within a bucket, items keep the order in which
//! they are emitted.

use rayon::prelude::*;

/// Groups what `emit` emits as `(bucket, item)` pairs (buckets below `buckets`): returns `start`
/// (`buckets + 1` offsets) and the items, bucket b's at `items[start[b]..start[b + 1]]` in emission
/// order. `emit` is called twice per part (one part per thread, each keeping the buckets of its
/// range), so it must emit the same sequence every time. Cost O(parts · emitted + buckets).
pub(crate) fn group_by_bucket<T, E>(buckets: usize, emit: E) -> (Vec<usize>, Vec<T>)
where
    T: Copy + Default + Send + Sync,
    E: Fn(&mut dyn FnMut(usize, T)) + Sync,
{
    let parts = rayon::current_num_threads().clamp(1, buckets.max(1));
    let bounds: Vec<usize> = (0..=parts).map(|p| p * buckets / parts).collect();
    let counts: Vec<Vec<usize>> = (0..parts)
        .into_par_iter()
        .map(|p| {
            let range = bounds[p]..bounds[p + 1];
            let mut count = vec![0usize; range.len()];
            emit(&mut |b, _| {
                if range.contains(&b) {
                    count[b - range.start] += 1;
                }
            });
            count
        })
        .collect();
    let start = prefix_sums(counts.iter().flatten().copied());
    drop(counts);
    let mut items = vec![T::default(); start[buckets]];
    let ranges = split_by(
        &mut items,
        bounds.windows(2).map(|w| start[w[1]] - start[w[0]]),
    );
    ranges.into_par_iter().enumerate().for_each(|(p, out)| {
        let range = bounds[p]..bounds[p + 1];
        let base = start[range.start];
        let mut fill: Vec<usize> = start[range.clone()].iter().map(|s| s - base).collect();
        emit(&mut |b, item| {
            if range.contains(&b) {
                out[fill[b - range.start]] = item;
                fill[b - range.start] += 1;
            }
        });
    });
    (start, items)
}

/// `[0, x0, x0 + x1, ...]`.
pub(crate) fn prefix_sums(counts: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut out = vec![0usize];
    for c in counts {
        out.push(out[out.len() - 1] + c);
    }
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
                    group_by_bucket(53, |out| {
                        for (i, &k) in keys.iter().enumerate() {
                            out(k, i);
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
}
