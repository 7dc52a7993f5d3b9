//! Batches of read-only searches over a state, each batch's answers applied to the state
//! (on the calling thread) before the next batch is searched: the shape of a reinsertion
//! round, where a batch's new places are found on one state of the tree and the moves
//! made one by one.
//!
//! A rayon map per batch wakes the pool's sleeping threads every time, which can cost as
//! much as the searching of a batch in a reinsertion round on small virtual machines.
//! Here the helpers are woken once per series and stay awake between batches, spinning
//! while the calling thread applies, and leave after [`IDLE`] without a new batch. Whoever
//! searches an item, its answer is the same (searches only read the state), so the results
//! never depend on the thread count.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{OnceLock, PoisonError, RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

/// How long a helper waits for the next batch before it leaves the rest to the calling
/// thread: well above the time an apply takes between two batches, well below a build's.
const IDLE: Duration = Duration::from_millis(1);

/// The claim word once the last batch is done.
const CLOSED: u64 = u64::MAX;

/// Spins before a waiting thread starts yielding its core instead.
const SPINS_BEFORE_YIELD: u32 = 2048;

/// For each batch of `batch` consecutive items, `search(state, item, scratch)` for every
/// item (on the calling thread and on helpers of the current rayon pool), then
/// `apply(state, batch, answers)` on the calling thread, the answers in item order.
/// `scratch` makes each thread's reusable working memory.
pub(crate) fn search_then_apply<S, T, W>(
    state: &mut S,
    items: &[T],
    batch: usize,
    scratch: impl Fn() -> W + Sync,
    search: impl Fn(&S, &T, &mut W) -> u32 + Sync,
    mut apply: impl FnMut(&mut S, &[T], &[u32]),
) where
    S: Send + Sync,
    T: Sync,
{
    let batch = batch.clamp(1, u32::MAX as usize);
    let helpers = rayon::current_num_threads().min(cores()).saturating_sub(1);
    if helpers == 0 || items.is_empty() {
        return super::batches_in_order(state, items, batch, scratch, search, apply);
    }
    let mut answers = Vec::with_capacity(batch.min(items.len()));
    let mut own = scratch();
    let board = Board::new(batch.min(items.len()), helpers + 1);
    let state = RwLock::new(state);
    rayon::in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| board.help(&state, items, batch, &scratch, &search));
        }
        // Closed however this ends, so that no helper waits for a batch that never comes.
        let _close = CloseOnDrop(&board);
        for (k, chunk) in items.chunks(batch).enumerate() {
            let generation = k as u64 + 1;
            board.open(generation);
            board.work(generation, chunk, &**read(&state), &search, &mut own);
            board.wait_for(chunk.len());
            answers.clear();
            answers.extend(board.answers.iter().take(chunk.len()).map(|a| a.load(Ordering::Relaxed)));
            apply(&mut **write(&state), chunk, &answers);
        }
    });
}

/// The threads worth using: more helpers than cores only take turns spinning.
fn cores() -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get))
}

/// What the calling thread and its helpers share through a series. The claim word and
/// the count, each written by every thread, sit on cache lines of their own.
struct Board {
    /// The open batch's generation (its number + 1) in the high half, the next unclaimed
    /// item of it in the low half; 0 before the first batch, [`CLOSED`] after the last.
    claim: OwnLine<AtomicU64>,
    /// Items of the open batch searched so far (each thread adds its share once).
    done: OwnLine<AtomicUsize>,
    answers: Vec<AtomicU32>,
    /// The threads searching: a claim takes a share of what is left for each.
    threads: usize,
    /// Set when a helper panicked: its claimed items will never be done.
    abandoned: AtomicBool,
}

/// A value alone on its cache line (two lines: the adjacent-line prefetcher pairs them).
#[repr(align(128))]
struct OwnLine<T>(T);

impl Board {
    fn new(batch: usize, threads: usize) -> Self {
        Self {
            claim: OwnLine(AtomicU64::new(0)),
            done: OwnLine(AtomicUsize::new(0)),
            answers: (0..batch).map(|_| AtomicU32::new(0)).collect(),
            threads,
            abandoned: AtomicBool::new(false),
        }
    }

    /// Opens batch `generation` for claiming. Every item of the previous batch is done,
    /// so no helper still counts into `done`.
    fn open(&self, generation: u64) {
        self.done.0.store(0, Ordering::Relaxed);
        // Release: a helper that claims from this word sees `done` reset.
        self.claim.0.store(generation << 32, Ordering::Release);
    }

    /// Claims and searches items of batch `generation` (`chunk`) until none is left or
    /// another batch has been opened. A claim takes half of an even share of what is left
    /// (at least one item): a few claims per batch rather than one per item, each writing
    /// answers that are mostly whole cache lines, and small claims at the end, where they
    /// balance the threads.
    fn work<S, T, W>(
        &self,
        generation: u64,
        chunk: &[T],
        state: &S,
        search: &impl Fn(&S, &T, &mut W) -> u32,
        scratch: &mut W,
    ) {
        let mut searched = 0;
        let mut word = self.claim.0.load(Ordering::Acquire);
        while word >> 32 == generation {
            let start = (word & u64::from(u32::MAX)) as usize;
            let left = chunk.len().saturating_sub(start);
            if left == 0 {
                break;
            }
            let take = (left / (2 * self.threads)).max(1);
            match self.claim.0.compare_exchange_weak(
                word,
                word + take as u64,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    let claimed = chunk.iter().zip(&self.answers).skip(start).take(take);
                    for (item, answer) in claimed {
                        answer.store(search(state, item, scratch), Ordering::Relaxed);
                    }
                    searched += take;
                    word = self.claim.0.load(Ordering::Acquire);
                }
                Err(now) => word = now,
            }
        }
        if searched > 0 {
            // Release: the caller that sees the count sees the answers.
            self.done.0.fetch_add(searched, Ordering::Release);
        }
    }

    /// Waits until `count` items of the open batch are done.
    fn wait_for(&self, count: usize) {
        let mut spins = 0;
        while self.done.0.load(Ordering::Acquire) < count {
            // Not reachable from input: only a bug in a search can get here, and rayon
            // re-raises the helper's own panic once the scope ends.
            assert!(!self.abandoned.load(Ordering::Relaxed), "a search panicked on a helper thread");
            back_off(&mut spins);
        }
    }

    /// A helper's loop: searches in each batch opened, until the series is closed or no
    /// batch has come for [`IDLE`].
    fn help<S, T, W>(
        &self,
        state: &RwLock<&mut S>,
        items: &[T],
        batch: usize,
        scratch: &impl Fn() -> W,
        search: &impl Fn(&S, &T, &mut W) -> u32,
    ) where
        S: Sync,
    {
        let _abandon = AbandonOnPanic(&self.abandoned);
        let mut own: Option<W> = None;
        let mut seen = 0;
        let mut spins = 0;
        let mut idle_since = Instant::now();
        loop {
            let word = self.claim.0.load(Ordering::Acquire);
            if word == CLOSED {
                return;
            }
            let generation = word >> 32;
            if generation == seen {
                back_off(&mut spins);
                // Checking the clock every few spins keeps it off the waiting loop's path.
                if spins % 64 == 0 && idle_since.elapsed() > IDLE {
                    return;
                }
                continue;
            }
            seen = generation;
            let start = (generation as usize - 1).saturating_mul(batch);
            let chunk = items.get(start..items.len().min(start.saturating_add(batch))).unwrap_or(&[]);
            let own = own.get_or_insert_with(scratch);
            self.work(generation, chunk, &**read(state), search, own);
            spins = 0;
            idle_since = Instant::now();
        }
    }
}

/// Spins a while, then yields the core: a waiting thread must not starve the one it waits
/// for when there are more threads than cores.
fn back_off(spins: &mut u32) {
    *spins = spins.saturating_add(1);
    if *spins < SPINS_BEFORE_YIELD {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

// A panicking search poisons nothing that matters: the state is only read while searching,
// and a panic while applying ends the series.
fn read<'a, 'b, S>(state: &'a RwLock<&'b mut S>) -> RwLockReadGuard<'a, &'b mut S> {
    state.read().unwrap_or_else(PoisonError::into_inner)
}

fn write<'a, 'b, S>(state: &'a RwLock<&'b mut S>) -> RwLockWriteGuard<'a, &'b mut S> {
    state.write().unwrap_or_else(PoisonError::into_inner)
}

struct CloseOnDrop<'a>(&'a Board);

impl Drop for CloseOnDrop<'_> {
    fn drop(&mut self) {
        self.0.claim.0.store(CLOSED, Ordering::Release);
    }
}

struct AbandonOnPanic<'a>(&'a AtomicBool);

impl Drop for AbandonOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn in_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_or_else(|e| panic!("{e}"), |p| p.install(f))
    }

    /// Each batch is searched on the state every earlier batch left: a running sum that
    /// each search reads and each apply changes gives the sequential answers exactly, at
    /// every thread count and batch size.
    #[test]
    fn every_batch_sees_the_state_the_earlier_ones_left() {
        let items: Vec<u32> = (0..1000).collect();
        let run = |batch: usize| {
            let mut state = (0u64, Vec::new());
            search_then_apply(
                &mut state,
                &items,
                batch,
                || 0u32,
                |state, &item, calls| {
                    *calls += 1;
                    (state.0 as u32).wrapping_mul(31).wrapping_add(item)
                },
                |state, chunk, answers| {
                    assert_eq!(chunk.len(), answers.len());
                    for (&item, &answer) in chunk.iter().zip(answers) {
                        state.1.push((item, answer));
                        state.0 = state.0.wrapping_add(u64::from(answer));
                    }
                },
            );
            state
        };
        for batch in [1, 7, 128, 1000, 5000] {
            let want = in_pool(1, || run(batch));
            assert_eq!(want.1.len(), items.len());
            for threads in [2, 4] {
                assert_eq!(in_pool(threads, || run(batch)), want, "batch {batch}, {threads} threads");
            }
        }
        assert_eq!(in_pool(2, || run(0)).1.len(), items.len(), "a zero batch counts as one item");
    }

    #[test]
    fn no_items_no_calls() {
        let mut applied = 0;
        in_pool(2, || {
            search_then_apply(&mut (), &[] as &[u8], 16, || (), |_, _, _| 0, |_, _, _| applied += 1)
        });
        assert_eq!(applied, 0);
    }
}
