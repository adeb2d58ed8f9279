//! Reading a cell's quantiles back: from its exact tail where the tail reaches the rank,
//! otherwise from the cumulative counts, placed inside the bin that holds the rank, with
//! that bin's count as the bound on the rank error.

use super::{CellLayout, EnvelopeCounts, cell_extreme, tail_size};
use crate::schema::Extreme;

impl CellLayout {
    /// Values of `cell` beyond its tail floor (all of which its tail holds, up to its size),
    /// counted from the spacings on that side of the floor's edge in the cell's `counts`
    /// ([`EnvelopeCounts::cell_counts`]).
    pub(super) fn beyond_floor(&self, cell: usize, counts: &[u64]) -> u64 {
        let floor = self.first_edge[cell] as usize + self.tail_floor[cell] as usize;
        let at = self.edge_counter[floor] as usize;
        let beyond = match cell_extreme(cell) {
            Extreme::Min => &counts[..at],
            Extreme::Max => &counts[at..],
        };
        beyond.iter().sum()
    }
    /// The quantiles of `cell` at `levels` (increasing; numpy's rank convention) over `n`
    /// values whose smallest and largest are `range`, each with the bound on its rank
    /// error (a number of values; 0 where exact).
    pub fn quantiles(
        &self,
        cell: usize,
        acc: &EnvelopeCounts,
        n: u64,
        range: [f64; 2],
        levels: &[f64],
    ) -> Vec<(f64, u64)> {
        let extreme = cell_extreme(cell);
        let mut out = vec![(f64::NAN, n); levels.len()];
        let mut pending: Vec<(usize, f64)> = Vec::new();
        let counts = acc.cell_counts(self, cell);
        let exact = (self.tail[cell] as u64).min(self.beyond_floor(cell, &counts));
        for (i, &q) in levels.iter().enumerate() {
            if tail_size(q, n, extreme) <= exact {
                out[i] = (acc.tails[cell].quantile(q, n, self.tail[cell] as usize), 0);
            } else {
                pending.push((i, q * (n as f64 - 1.0)));
            }
        }
        let mut pending = pending.into_iter().peekable();
        let (e0, e1) = (self.first_edge[cell] as usize, self.first_edge[cell + 1] as usize);
        let (edges, edge_counter) = (&self.edges[e0..e1], &self.edge_counter[e0..e1]);
        let mut below = 0u64;
        for g in 0..edges.len() - 1 {
            let Some(&(_, rank)) = pending.peek() else { break };
            let bins = edge_counter[g] as usize..edge_counter[g + 1] as usize;
            // A spacing below the next rank wanted is passed by its total alone.
            let total: u64 = counts[bins.clone()].iter().sum();
            if rank >= (below + total) as f64 {
                below += total;
                continue;
            }
            for (lo, hi, c) in spacing_bins(edges[g], edges[g + 1], &counts[bins], range) {
                while let Some(&(i, rank)) = pending.peek() {
                    if rank >= (below + c) as f64 {
                        break;
                    }
                    let inside = ((rank - below as f64 + 0.5) / c as f64).min(1.0);
                    out[i] = if lo == hi { (lo, 0) } else { (lo + inside * (hi - lo), c) };
                    pending.next();
                }
                below += c;
            }
        }
        out
    }
}

/// The non-empty bins of the spacing `[bottom, top)` whose equal bins have `counts`, in
/// increasing order: the smallest and largest value each can hold (inside the cell's
/// `range`) and its count.
fn spacing_bins(bottom: f64, top: f64, counts: &[u64], range: [f64; 2]) -> impl Iterator<Item = (f64, f64, u64)> + '_ {
    let sub = counts.len();
    let at = move |j: usize| {
        if j == 0 {
            bottom
        } else if j == sub {
            top
        } else {
            bottom + j as f64 / sub as f64 * (top - bottom)
        }
    };
    counts.iter().enumerate().filter(|&(_, &c)| c > 0).map(move |(j, &c)| {
        // Half-open [lo, hi), clipped to the values the cell holds.
        (at(j).max(range[0]), at(j + 1).next_down().min(range[1]), c)
    })
}
