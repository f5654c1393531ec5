//! Running a frame's pieces on the matcher's threads. The caller's thread always takes a
//! share itself: handing every piece to the pool would leave it asleep and wake one more
//! thread a frame (tens of microseconds in a VM, a share of a sub-millisecond frame).
//!
//! The pieces are shared out as the threads get to them, not in fixed halves: a thread that
//! starts late or runs slow (a core the host gives to someone else for a while, the usual
//! case on a shared VM) takes fewer pieces, and the frame waits for it less. A piece's
//! result never depends on the thread that ran it, so the map is the same either way.

use std::sync::{Mutex, PoisonError};

/// The next piece of a shared queue.
fn next<T: Iterator>(queue: &Mutex<T>) -> Option<T::Item> {
    queue.lock().unwrap_or_else(PoisonError::into_inner).next()
}

/// `f` on every item, in any order: with a pool, the calling thread and up to one pool
/// thread fewer than the pool has (one is left for a piece that splits again) each take
/// the next item until none is left.
pub(crate) fn each<I: Send>(
    pool: Option<&rayon::ThreadPool>,
    items: impl IntoIterator<Item = I, IntoIter: Send>,
    f: impl Fn(I) + Sync,
) {
    let items = items.into_iter();
    match pool {
        Some(pool) => {
            // No helper for an item the caller would take anyway: one that finds nothing
            // left still has to start before the scope ends.
            let most = items.size_hint().1.unwrap_or(usize::MAX);
            let helpers = (pool.current_num_threads() - 1).min(most.saturating_sub(1));
            let queue = Mutex::new(items);
            let work = || {
                while let Some(item) = next(&queue) {
                    f(item);
                }
            };
            let work = &work;
            pool.in_place_scope(|s| {
                for _ in 0..helpers {
                    s.spawn(move |_| work());
                }
                work();
            })
        }
        None => items.for_each(f),
    }
}

/// `f(worker, item)` on every item, in any order, each running thread holding one of
/// `workers` (its own buffers) for all the items it takes: as [`each`], with at most one
/// thread per worker.
pub(crate) fn share<W: Send, I: Send>(
    pool: Option<&rayon::ThreadPool>,
    workers: &mut [W],
    items: impl IntoIterator<Item = I, IntoIter: Send>,
    f: impl Fn(&mut W, I) + Sync,
) {
    let queue = Mutex::new(items.into_iter());
    each(pool, workers, |w| {
        while let Some(item) = next(&queue) {
            f(w, item);
        }
    });
}

/// `a` and `b`, beside each other where there is a pool: `a` on the calling thread.
pub(crate) fn both(
    pool: Option<&rayon::ThreadPool>,
    a: impl FnOnce() + Send,
    b: impl FnOnce() + Send,
) {
    match pool {
        Some(pool) => pool.in_place_scope(|s| {
            s.spawn(|_| b());
            a();
        }),
        None => {
            a();
            b();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn every_item_runs_once_on_any_pool() {
        for threads in 1..=4 {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for n in [0, 1, 2, 3, 7, 64] {
                let mut out = vec![0usize; n];
                each(Some(&pool), out.iter_mut().enumerate(), |(i, o)| {
                    *o += i + 1
                });
                assert_eq!(out, (1..=n).collect::<Vec<_>>(), "{threads} threads, {n}");
                // Each worker's count of items: all of them in all, whoever ran them.
                let mut workers = vec![0usize; threads];
                let done = AtomicUsize::new(0);
                share(Some(&pool), &mut workers, 0..n, |w, _| {
                    *w += 1;
                    done.fetch_add(1, Ordering::Relaxed);
                });
                assert_eq!(workers.iter().sum::<usize>(), n);
                assert_eq!(done.into_inner(), n);
            }
        }
    }

    #[test]
    fn a_piece_may_split_again() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let total = AtomicUsize::new(0);
        each(Some(&pool), 0..4, |i| {
            each(Some(&pool), 0..4, |j| {
                total.fetch_add(i * 4 + j, Ordering::Relaxed);
            })
        });
        assert_eq!(total.into_inner(), (0..16).sum::<usize>());
    }
}
