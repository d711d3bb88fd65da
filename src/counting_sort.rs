//! The stable counting sort by which the engine groups items under a small integer key:
//! particles by cell (`neighbor::CellGrid`), a list's pairs by their second member (the
//! incidence of `neighbor::PairTable`), stored contacts by the row of the new list that owns
//! them (`friction::ContactHistory::in_rows_of`). Stable, so the items of one key keep their
//! old order: that order is summed in, and the bits depend on it.

/// Items grouped by key, in CSR form.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grouped {
    /// `start[k]..start[k + 1]` is key k's range of `order`; `buckets + 1` of them.
    pub start: Vec<u32>,
    /// The item indices, key by key, each key's in ascending order.
    pub order: Vec<u32>,
}

impl Grouped {
    /// The items of key `k`.
    pub fn of(&self, k: usize) -> &[u32] {
        &self.order[self.start[k] as usize..self.start[k + 1] as usize]
    }
}

/// Group the items `0..items` by `key(item)`, which must be below `buckets` (two passes, one
/// to count and one to place, so `key` is called twice per item and must be cheap).
pub fn group_by(items: usize, buckets: usize, key: impl Fn(usize) -> usize) -> Grouped {
    let mut start = vec![0u32; buckets + 1];
    for k in 0..items {
        start[key(k) + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    let mut next = start.clone();
    let mut order = vec![0u32; items];
    for k in 0..items {
        let b = key(k);
        order[next[b] as usize] = k as u32;
        next[b] += 1;
    }
    Grouped { start, order }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the standard library's stable sort by key, on keys with many repeats and
    /// empty buckets (key 0 and the last are unused).
    #[test]
    fn groups_like_a_stable_sort_by_key() {
        let keys: Vec<usize> =
            (0..500u64).map(|k| 1 + (k.wrapping_mul(2_654_435_761) >> 7) as usize % 37).collect();
        let g = group_by(keys.len(), 39, |k| keys[k]);
        let mut expect: Vec<u32> = (0..keys.len() as u32).collect();
        expect.sort_by_key(|&k| keys[k as usize]);
        assert_eq!(g.order, expect);
        assert_eq!(g.start.len(), 40);
        for b in 0..39 {
            let members = g.of(b);
            assert_eq!(members.len(), keys.iter().filter(|&&k| k == b).count());
            assert!(members.iter().all(|&k| keys[k as usize] == b));
        }
        assert_eq!(g.start[0], 0);
        assert_eq!(g.start[1], 0);
        assert_eq!(g.start[39], 500);
    }

    #[test]
    fn no_items_gives_empty_buckets() {
        let g = group_by(0, 3, |_| unreachable!());
        assert_eq!(g, Grouped { start: vec![0; 4], order: vec![] });
    }
}
