//! Many inputs at once: in parallel on a pool, results in the inputs' order, a failure costing
//! only its own result (a batch never stops at the first bad file).

use std::collections::HashSet;
use std::hash::Hash;

use rayon::prelude::*;

/// `work` on every item on `pool`, in parallel; `done` sees each item and its result as it
/// finishes (for progress and messages), and the results come back in the items' order.
pub fn each<T, R, E>(
    pool: &rayon::ThreadPool,
    items: &[T],
    work: impl Fn(&T) -> Result<R, E> + Sync,
    done: impl Fn(&T, &Result<R, E>) + Sync,
) -> Vec<Result<R, E>>
where
    T: Sync,
    R: Send,
    E: Send,
{
    pool.install(|| {
        items
            .par_iter()
            .map(|item| {
                let result = work(item);
                done(item, &result);
                result
            })
            .collect()
    })
}

/// The distinct items of `items`, in the order they first appear (each input loaded once however
/// many pairs or queries name it).
pub fn distinct<T: Eq + Hash + Clone>(items: impl IntoIterator<Item = T>) -> Vec<T> {
    let mut seen = HashSet::new();
    items
        .into_iter()
        .filter(|item| seen.insert(item.clone()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_keep_the_order_and_failures_stay_their_own() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let seen = std::sync::atomic::AtomicUsize::new(0);
        let out = each(
            &pool,
            &[1, 2, 3, 4],
            |&x| if x == 3 { Err("three") } else { Ok(10 * x) },
            |_, _| {
                seen.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            },
        );
        assert_eq!(out, vec![Ok(10), Ok(20), Err("three"), Ok(40)]);
        assert_eq!(seen.into_inner(), 4);
        assert_eq!(distinct([3, 1, 3, 2, 1]), vec![3, 1, 2]);
    }
}
