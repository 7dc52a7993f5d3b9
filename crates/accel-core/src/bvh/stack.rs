//! A fixed-capacity stack that is not initialised up front.
//!
//! Traversal stacks are sized for the worst case (hundreds of entries) but a ray uses a
//! few: zero-filling the whole array for every ray cost a measurable share of closest-hit
//! throughput (`accel bench`, primary rays). Entries are written only when pushed.

#![allow(unsafe_code)]

use std::mem::MaybeUninit;

/// At most `N` entries of a `Copy` type; pushing onto a full stack panics (callers size it
/// so that it cannot happen: the builders' depth bound).
pub(crate) struct FixedStack<T: Copy, const N: usize> {
    slots: [MaybeUninit<T>; N],
    len: usize,
}

impl<T: Copy, const N: usize> FixedStack<T, N> {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Self { slots: [const { MaybeUninit::uninit() }; N], len: 0 }
    }

    #[inline(always)]
    pub(crate) fn push(&mut self, value: T) {
        // Bounds-checked: a push past `N` panics instead of writing out of bounds.
        self.slots[self.len].write(value);
        self.len += 1;
    }

    #[inline(always)]
    pub(crate) fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: slots `0..len` (before the decrement) were all written by `push`, and
        // nothing else writes or moves them; `T: Copy`, so reading leaves no double drop.
        Some(unsafe { self.slots[self.len].assume_init_read() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn last_in_first_out_and_empty() {
        let mut s: FixedStack<(u32, f32), 4> = FixedStack::new();
        assert_eq!(s.pop(), None);
        s.push((1, 1.0));
        s.push((2, 2.0));
        assert_eq!(s.pop(), Some((2, 2.0)));
        s.push((3, 3.0));
        assert_eq!(s.pop(), Some((3, 3.0)));
        assert_eq!(s.pop(), Some((1, 1.0)));
        assert_eq!(s.pop(), None);
    }

    #[test]
    #[should_panic]
    fn pushing_past_capacity_panics_rather_than_overflowing() {
        let mut s: FixedStack<u8, 2> = FixedStack::new();
        for i in 0..3 {
            s.push(i);
        }
    }
}
