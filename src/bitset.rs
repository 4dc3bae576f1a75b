//! A fixed-length bitset over state indices, the verifier's workhorse.

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Bitset {
    words: Vec<u64>,
    len: u64,
}

impl Bitset {
    pub fn new(len: u64) -> Bitset {
        Bitset {
            words: vec![0; len.div_ceil(64) as usize],
            len,
        }
    }

    pub fn full(len: u64) -> Bitset {
        let mut b = Bitset {
            words: vec![!0; len.div_ceil(64) as usize],
            len,
        };
        b.trim();
        b
    }

    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    pub fn words(&self) -> &[u64] {
        &self.words
    }

    pub fn words_mut(&mut self) -> &mut [u64] {
        &mut self.words
    }

    /// Clears the bits past `len` in the last word, which `!` sets.
    fn trim(&mut self) {
        let extra = self.words.len() as u64 * 64 - self.len;
        if extra > 0 {
            if let Some(last) = self.words.last_mut() {
                *last &= !0u64 >> extra;
            }
        }
    }

    #[inline]
    pub fn get(&self, i: u64) -> bool {
        (self.words[(i >> 6) as usize] >> (i & 63)) & 1 == 1
    }

    #[inline]
    pub fn set(&mut self, i: u64) {
        self.words[(i >> 6) as usize] |= 1 << (i & 63);
    }

    #[inline]
    pub fn clear(&mut self, i: u64) {
        self.words[(i >> 6) as usize] &= !(1 << (i & 63));
    }

    /// Sets every bit in `[start, end)`.
    pub fn set_range(&mut self, start: u64, end: u64) {
        if start >= end {
            return;
        }
        let (sw, ew) = ((start >> 6) as usize, ((end - 1) >> 6) as usize);
        let smask = !0u64 << (start & 63);
        let emask = !0u64 >> (63 - ((end - 1) & 63));
        if sw == ew {
            self.words[sw] |= smask & emask;
        } else {
            self.words[sw] |= smask;
            for w in &mut self.words[sw + 1..ew] {
                *w = !0;
            }
            self.words[ew] |= emask;
        }
    }

    pub fn count(&self) -> u64 {
        self.words.iter().map(|w| u64::from(w.count_ones())).sum()
    }

    pub fn and_with(&mut self, o: &Bitset) {
        for (a, b) in self.words.iter_mut().zip(&o.words) {
            *a &= b;
        }
    }

    pub fn or_with(&mut self, o: &Bitset) {
        for (a, b) in self.words.iter_mut().zip(&o.words) {
            *a |= b;
        }
    }

    pub fn and_not_with(&mut self, o: &Bitset) {
        for (a, b) in self.words.iter_mut().zip(&o.words) {
            *a &= !b;
        }
    }

    pub fn negate(&mut self) {
        for a in &mut self.words {
            *a = !*a;
        }
        self.trim();
    }

    pub fn is_subset_of(&self, o: &Bitset) -> bool {
        self.words.iter().zip(&o.words).all(|(a, b)| a & !b == 0)
    }

    pub fn intersects(&self, o: &Bitset) -> bool {
        self.words.iter().zip(&o.words).any(|(a, b)| a & b != 0)
    }

    /// The indices of the set bits, in increasing order.
    pub fn ones(&self) -> impl Iterator<Item = u64> + '_ {
        self.words.iter().enumerate().flat_map(|(wi, &w)| {
            let mut w = w;
            std::iter::from_fn(move || {
                if w == 0 {
                    return None;
                }
                let t = w.trailing_zeros();
                w &= w - 1;
                Some(wi as u64 * 64 + u64::from(t))
            })
        })
    }

    pub fn first_one(&self) -> Option<u64> {
        self.ones().next()
    }

    pub fn last_one(&self) -> Option<u64> {
        let (i, w) = self.words.iter().enumerate().rev().find(|(_, &w)| w != 0)?;
        Some(i as u64 * 64 + 63 - u64::from(w.leading_zeros()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_and_last_ones() {
        let mut b = Bitset::new(200);
        assert_eq!((b.first_one(), b.last_one()), (None, None));
        b.set(3);
        b.set(130);
        assert_eq!((b.first_one(), b.last_one()), (Some(3), Some(130)));
    }

    #[test]
    fn ranges_and_negation() {
        let mut b = Bitset::new(200);
        b.set_range(3, 130);
        assert_eq!(b.count(), 127);
        assert!(b.get(3) && b.get(129) && !b.get(130) && !b.get(2));
        b.negate();
        assert_eq!(b.count(), 73);
        let ones: Vec<u64> = b.ones().take(4).collect();
        assert_eq!(ones, vec![0, 1, 2, 130]);
    }

    #[test]
    fn single_word_range() {
        let mut b = Bitset::new(64);
        b.set_range(63, 64);
        assert_eq!(b.ones().collect::<Vec<_>>(), vec![63]);
        b.set_range(0, 64);
        assert_eq!(b.count(), 64);
    }
}
