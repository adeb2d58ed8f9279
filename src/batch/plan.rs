//! The ensemble cut into blocks: the unit of work, of merging and of resuming.
//!
//! Block `b` holds winds `b·B .. min((b+1)·B, N)`. Every statistic is merged block by
//! block in block order, so results do not depend on threads, scheduling or sharding.

use std::ops::Range;

/// N winds in blocks of B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Blocks {
    /// Ensemble size N.
    pub winds: u64,
    /// Winds per block B.
    pub block_size: u64,
}

impl Blocks {
    /// Number of blocks.
    pub fn count(&self) -> u64 {
        self.winds.div_ceil(self.block_size)
    }

    /// Wind indices of block `b`.
    pub fn range(&self, b: u64) -> Range<u64> {
        let start = b * self.block_size;
        start..(start + self.block_size).min(self.winds)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_the_ensemble_once() {
        let b = Blocks { winds: 10_001, block_size: 1024 };
        assert_eq!(b.count(), 10);
        assert_eq!(b.range(0), 0..1024);
        assert_eq!(b.range(9), 9216..10_001);
        let total: u64 = (0..b.count()).map(|i| b.range(i).count() as u64).sum();
        assert_eq!(total, 10_001);
    }
}
