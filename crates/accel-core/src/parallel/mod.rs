//! Data-parallel loops of the build, on rayon's threads with the `parallel` feature and
//! in order without it. Every helper gives the same result either way, at any thread
//! count: maps are element-wise, and sums add fixed-size chunks in a fixed order, so a
//! floating-point total never depends on how the work was split.

#[cfg(feature = "parallel")]
mod batches;
#[cfg(feature = "parallel")]
pub(crate) use batches::search_then_apply;

/// Elements per chunk of [`sum_by_chunks`]: large enough that a chunk outweighs a task.
const SUM_CHUNK: usize = 4096;

/// Fewest elements a map hands to one task. Waking a sleeping thread can cost more (on
/// small virtual machines) than a map over a few thousand elements takes on one thread:
/// smaller maps stay on the calling thread.
#[cfg(feature = "parallel")]
pub(crate) const MIN_TASK: usize = 4096;

/// `(a(), b())`, the two side by side on rayon's threads where available.
pub(crate) fn join<A: Send, B: Send>(a: impl FnOnce() -> A + Send, b: impl FnOnce() -> B + Send) -> (A, B) {
    #[cfg(feature = "parallel")]
    {
        rayon::join(a, b)
    }
    #[cfg(not(feature = "parallel"))]
    (a(), b())
}

/// `f` of every element of `items`, in order (on rayon's threads, in tasks of at least
/// `MIN_TASK` elements).
pub(crate) fn map<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter().with_min_len(MIN_TASK).map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    items.iter().map(f).collect()
}

/// `f` of every element of `items`, in order, each element a task of its own: for a few
/// large pieces of work, which [`map`] would keep on one thread.
pub(crate) fn map_tasks<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter().with_max_len(1).map(f).collect()
    }
    #[cfg(not(feature = "parallel"))]
    items.iter().map(f).collect()
}

/// Elements a task of [`fill_chunks`] takes: a ray walk costs far more than a map's
/// element, so a task of this many rays outweighs waking a thread.
const FILL_TASK: usize = 256;

/// `f(items_chunk, out_chunk)` over the first `min(items.len(), out.len())` elements in
/// consecutive chunks of `chunk` (the last may be shorter), returning how many elements;
/// on rayon's threads in tasks of [`FILL_TASK`] elements. `chunk` divides `FILL_TASK` (or
/// is rounded down to a divisor) so the chunks are the same at any thread count, and so is
/// the result when `f` depends only on its chunk. Allocates nothing.
pub(crate) fn fill_chunks<T: Sync, U: Send>(
    items: &[T],
    out: &mut [U],
    chunk: usize,
    f: impl Fn(&[T], &mut [U]) + Sync + Send,
) -> usize {
    let n = items.len().min(out.len());
    let (items, out) = (&items[..n], &mut out[..n]);
    let chunk = (1..=chunk.clamp(1, FILL_TASK)).rev().find(|c| FILL_TASK.is_multiple_of(*c)).unwrap_or(1);
    let task = |(out, items): (&mut [U], &[T])| {
        for (out, items) in out.chunks_mut(chunk).zip(items.chunks(chunk)) {
            f(items, out);
        }
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        out.par_chunks_mut(FILL_TASK).zip(items.par_chunks(FILL_TASK)).for_each(task);
    }
    #[cfg(not(feature = "parallel"))]
    out.chunks_mut(FILL_TASK).zip(items.chunks(FILL_TASK)).for_each(task);
    n
}

/// `f` of every element of `items`, its two parts in two vectors, in one pass.
pub(crate) fn map_unzip<T: Sync, A: Send, B: Send>(
    items: &[T],
    f: impl Fn(&T) -> (A, B) + Sync + Send,
) -> (Vec<A>, Vec<B>) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        items.par_iter().with_min_len(MIN_TASK).map(f).unzip()
    }
    #[cfg(not(feature = "parallel"))]
    items.iter().map(f).unzip()
}

/// `f(i)` for every `i` in `0..n`, in order, on rayon's threads (in tasks of at least
/// `MIN_TASK` indices); only parallel code needs it.
#[cfg(feature = "parallel")]
pub(crate) fn map_indices<U: Send>(n: usize, f: impl Fn(usize) -> U + Sync + Send) -> Vec<U> {
    use rayon::prelude::*;
    (0..n).into_par_iter().with_min_len(MIN_TASK).map(f).collect()
}

/// For each batch of `batch` consecutive items, `search(state, item, scratch)` for every
/// item, then `apply(state, batch, answers)`, the answers in item order (with the
/// `parallel` feature the searches run on the pool's threads, which stay awake from batch
/// to batch; see `batches`). `scratch` makes each thread's reusable working memory.
#[cfg(not(feature = "parallel"))]
pub(crate) fn search_then_apply<S, T, W>(
    state: &mut S,
    items: &[T],
    batch: usize,
    scratch: impl Fn() -> W,
    search: impl Fn(&S, &T, &mut W) -> u32,
    apply: impl FnMut(&mut S, &[T], &[u32]),
) {
    batches_in_order(state, items, batch.max(1), scratch, search, apply);
}

/// [`search_then_apply`] on the calling thread alone.
fn batches_in_order<S, T, W>(
    state: &mut S,
    items: &[T],
    batch: usize,
    scratch: impl Fn() -> W,
    search: impl Fn(&S, &T, &mut W) -> u32,
    mut apply: impl FnMut(&mut S, &[T], &[u32]),
) {
    let mut answers = Vec::with_capacity(batch.min(items.len()));
    let mut own = scratch();
    for chunk in items.chunks(batch) {
        answers.clear();
        answers.extend(chunk.iter().map(|item| search(state, item, &mut own)));
        apply(state, chunk, &answers);
    }
}

/// `Σ f(i)` over `i` in `0..n`, added within chunks of [`SUM_CHUNK`] indices and then
/// chunk by chunk, in index order; no allocation. [`sum_by_chunks`] gives the same bits.
pub(crate) fn sum_by_chunks_in_order(n: usize, f: impl Fn(usize) -> f64) -> f64 {
    (0..n.div_ceil(SUM_CHUNK)).map(|c| chunk_sum(c, n, &f)).fold(0.0, |sum, x| sum + x)
}

/// [`sum_by_chunks_in_order`] with the chunks on rayon's threads: the same bits at any
/// thread count (a plain parallel sum adds in an order that depends on how rayon split
/// the work).
pub(crate) fn sum_by_chunks(n: usize, f: impl Fn(usize) -> f64 + Sync + Send) -> f64 {
    let chunks = n.div_ceil(SUM_CHUNK);
    #[cfg(feature = "parallel")]
    let sums: Vec<f64> = {
        use rayon::prelude::*;
        (0..chunks).into_par_iter().map(|c| chunk_sum(c, n, &f)).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let sums: Vec<f64> = (0..chunks).map(|c| chunk_sum(c, n, &f)).collect();
    sums.into_iter().fold(0.0, |sum, x| sum + x)
}

fn chunk_sum(c: usize, n: usize, f: impl Fn(usize) -> f64) -> f64 {
    (c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n)).map(f).fold(0.0, |sum, x| sum + x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_keep_the_order() {
        let items: Vec<u32> = (0..10_000).collect();
        assert_eq!(map(&items, |&x| x * 3), (0..10_000).map(|x| x * 3).collect::<Vec<_>>());
        assert_eq!(map_tasks(&[3, 1, 2], |&x| x * 10), vec![30, 10, 20]);
        let (doubled, text) = map_unzip(&items, |&x| (2 * x, x.to_string()));
        assert_eq!(doubled, (0..10_000).map(|x| 2 * x).collect::<Vec<_>>());
        assert_eq!((text.len(), text[9_999].as_str()), (10_000, "9999"));
        #[cfg(feature = "parallel")]
        {
            assert_eq!(map_indices(5, |i| i * i), vec![0, 1, 4, 9, 16]);
            assert_eq!(map_indices(20_000, |i| i)[19_999], 19_999);
            assert!(map_indices(0, |i| i).is_empty());
        }
    }

    /// The chunked sum is the sequential chunk-by-chunk sum, bit for bit, whatever rayon
    /// does: terms of very different sizes make any other order give other bits.
    #[test]
    fn chunked_sums_add_in_a_fixed_order() {
        let term = |i: usize| if i.is_multiple_of(7) { 1e16 } else { 0.1 + i as f64 * 1e-3 };
        for n in [0, 1, SUM_CHUNK - 1, SUM_CHUNK, 3 * SUM_CHUNK + 17] {
            let mut want = 0.0f64;
            for c in 0..n.div_ceil(SUM_CHUNK) {
                let mut chunk = 0.0f64;
                for i in c * SUM_CHUNK..((c + 1) * SUM_CHUNK).min(n) {
                    chunk += term(i);
                }
                want += chunk;
            }
            assert_eq!(sum_by_chunks(n, term).to_bits(), want.to_bits(), "n = {n}");
            assert_eq!(sum_by_chunks_in_order(n, term).to_bits(), want.to_bits(), "n = {n}");
        }
    }
}
