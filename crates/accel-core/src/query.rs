//! What queries that write into caller-provided buffers return.

/// Outcome of a query that writes ids into a caller-provided slice.
///
/// `count` ids were written to the front of the slice. When `truncated` is true the slice
/// was full and at least one more result exists: the query stopped there rather than drop
/// results silently. Nothing is ever written past the slice.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryResult {
    /// Ids written.
    pub count: usize,
    /// True when more results existed than the slice could hold.
    pub truncated: bool,
}

/// Pushes ids into a fixed slice, noting overflow.
pub(crate) struct SliceSink<'a> {
    out: &'a mut [u32],
    result: QueryResult,
}

impl<'a> SliceSink<'a> {
    #[inline]
    pub(crate) fn new(out: &'a mut [u32]) -> Self {
        Self { out, result: QueryResult::default() }
    }

    /// Stores `id`; returns `false` (and marks truncation) when the slice is full.
    #[inline]
    pub(crate) fn push(&mut self, id: u32) -> bool {
        match self.out.get_mut(self.result.count) {
            Some(slot) => {
                *slot = id;
                self.result.count += 1;
                true
            }
            None => {
                self.result.truncated = true;
                false
            }
        }
    }

    #[inline]
    pub(crate) fn finish(self) -> QueryResult {
        self.result
    }
}
