//! Membership tests for the arm-apart searches ([`super::apart`]). For every move it tries, a
//! search asks whether a node is a member of another (of the walk's node at a step, or of
//! the lower level's node of a two-level state). These answer from bit sets and a reverse
//! index, not from a binary search of a member list: at fig. 6's narrowest gap the two-level
//! search asked about 34 million pairs, and the binary searches were most of its time.
//!
//! They only answer faster: every answer is the member lists' own, so the searches expand
//! the same states and find the same walks.

use super::level::Level;

/// The members of the walk's node at each step, as bit sets over the nodes of the level
/// above (steps at the same node share one). All are made at once: a set costs a few hundred
/// words at most, little beside a search, and the test is then one load.
pub(super) struct StepSets {
    /// The slot of every step's set.
    slot: Vec<u32>,
    /// Words per set.
    words: usize,
    /// The sets' words, slot after slot.
    bits: Vec<u64>,
}

impl StepSets {
    /// The members in `lvl` of the nodes `nodes` (one per step), as sets over `above` nodes.
    pub(super) fn new(lvl: &Level, nodes: &[u32], above: usize) -> StepSets {
        let words = above.div_ceil(64).max(1);
        let mut made: crate::FastMap<u32, u32> = crate::FastMap::default();
        let mut bits = Vec::new();
        let slot = nodes
            .iter()
            .map(|&n| {
                *made.entry(n).or_insert_with(|| {
                    let base = bits.len();
                    bits.resize(base + words, 0u64);
                    for &u in lvl.members(n) {
                        bits[base + u as usize / 64] |= 1 << (u % 64);
                    }
                    (base / words) as u32
                })
            })
            .collect();
        StepSets { slot, words, bits }
    }

    /// Every member in `lvl` of the nodes `nodes` (one per step), sorted, each once: the
    /// nodes of the level above that a walk over `nodes` can meet (a two-level search's
    /// lower arm ends only at them, so only their [`Owners`] count).
    pub(super) fn reach(lvl: &Level, nodes: &[u32]) -> Vec<u32> {
        let mut walked = nodes.to_vec();
        walked.sort_unstable();
        walked.dedup();
        let mut reach: Vec<u32> = (walked.iter())
            .flat_map(|&n| lvl.members(n))
            .copied()
            .collect();
        reach.sort_unstable();
        reach.dedup();
        reach
    }

    /// Whether node `u` of the level above is a member of the walk's node at step `t`.
    #[inline]
    pub(super) fn has(&self, t: usize, u: u32) -> bool {
        let word = self.slot[t] as usize * self.words + u as usize / 64;
        self.bits[word] >> (u % 64) & 1 == 1
    }
}

/// The members of a level turned round: for every node of the level above, the nodes of
/// `lvl` it is a member of, in increasing order, among the nodes a search can meet (the
/// members of its walk's nodes: a level can hold millions of members, a walk's nodes a few
/// thousand).
pub(super) struct Owners {
    first: Vec<u32>,
    list: Vec<u32>,
}

impl Owners {
    /// The owners among `nodes` of `lvl` (sorted, distinct) of each of the `above` nodes of
    /// the level above.
    pub(super) fn among(lvl: &Level, nodes: &[u32], above: usize) -> Owners {
        debug_assert!(
            nodes.windows(2).all(|w| w[0] < w[1]),
            "nodes sorted, distinct"
        );
        let mut first = vec![0u32; above + 1];
        for &n in nodes {
            for &m in lvl.members(n) {
                first[m as usize + 1] += 1;
            }
        }
        for i in 0..above {
            first[i + 1] += first[i];
        }
        let mut fill = first.clone();
        let mut list = vec![0u32; first[above] as usize];
        // Nodes in increasing order, so every list comes out sorted.
        for &n in nodes {
            for &m in lvl.members(n) {
                list[fill[m as usize] as usize] = n;
                fill[m as usize] += 1;
            }
        }
        Owners { first, list }
    }

    /// The nodes that have `m` as a member.
    #[inline]
    pub(super) fn of(&self, m: u32) -> &[u32] {
        &self.list[self.first[m as usize] as usize..self.first[m as usize + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A level of `n` nodes whose members (in a level above of `above` nodes) are `mem`.
    fn level(mem: &[&[u32]]) -> Level {
        let mut lvl = Level::default();
        lvl.mem_first.push(0);
        for m in mem {
            lvl.mem.extend_from_slice(m);
            lvl.mem_first.push(lvl.mem.len() as u32);
            lvl.node_pos.push(0);
        }
        lvl
    }

    #[test]
    fn the_sets_and_the_owners_answer_as_the_member_lists() {
        let mem: [&[u32]; 4] = [&[0, 3, 64, 130], &[], &[3, 129, 130], &[1, 2, 3]];
        let lvl = level(&mem);
        let above = 131;
        let walk = vec![0, 0, 2, 1, 3, 2];
        let sets = StepSets::new(&lvl, &walk, above);
        for t in [4, 0, 5, 1, 3, 2] {
            for u in 0..above as u32 {
                let want = lvl.members(walk[t]).binary_search(&u).is_ok();
                assert_eq!(sets.has(t, u), want, "step {t}, node {u}");
            }
        }
        // The members a walk over nodes 2, 0, 2 meets: those of 0 and 2, sorted, each once.
        assert_eq!(StepSets::reach(&lvl, &[2, 0, 2]), vec![0, 3, 64, 129, 130]);
        for among in [vec![0, 1, 2, 3], vec![0, 2], vec![3], vec![]] {
            let owners = Owners::among(&lvl, &among, above);
            for m in 0..above as u32 {
                let want: Vec<u32> = among
                    .iter()
                    .copied()
                    .filter(|&n| lvl.members(n).contains(&m))
                    .collect();
                assert_eq!(owners.of(m), &want[..], "node {m} among {among:?}");
            }
        }
    }
}
