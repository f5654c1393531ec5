//! Running a frame's pieces on the matcher's threads. The caller's thread always takes a
//! piece itself: handing every piece to the pool would leave it asleep and wake one more
//! thread a frame (tens of microseconds in a VM, a share of a sub-millisecond frame).

/// `f` on every item: with a pool, the first on the calling thread and the others on the
/// pool's threads beside it.
pub(crate) fn each<I: Send>(
    pool: Option<&rayon::ThreadPool>,
    items: impl IntoIterator<Item = I>,
    f: impl Fn(I) + Sync,
) {
    match pool {
        Some(pool) => {
            let f = &f;
            pool.in_place_scope(|s| {
                let mut items = items.into_iter();
                let first = items.next();
                for item in items {
                    s.spawn(move |_| f(item));
                }
                if let Some(item) = first {
                    f(item);
                }
            })
        }
        None => items.into_iter().for_each(f),
    }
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
