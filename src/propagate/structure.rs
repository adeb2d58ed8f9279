//! The zero structure of the step and output matrices, found once when the propagator is
//! built, and the coefficients packed without their structural zeros.
//!
//! A realistic vehicle is sparse in blocks: pitch and yaw do not couple, so half of Φ_k,
//! Γ_k and of every output row C_k, D_k is zero at every step; an output depends on a few
//! states. An entry that is zero at every output step is left out of the arithmetic
//! altogether, which halves W2's work. Leaving out a term `0 · x` changes no sum of
//! finite values, except that a sum of nothing but such terms is +0 where it was ±0.
//!
//! Rows of the state update with the same nonzero columns and inputs form a
//! [`StateBlock`], stored as one small dense matrix per step. Linear outputs with the same
//! nonzero columns and inputs are walked together, up to [`TASK_OUTPUTS`] at a time, as an
//! [`OutputTask`]: each state loaded at a step then serves all of them, as in the
//! register-blocked micro-kernel of a matrix product.

/// Most linear outputs walked together in one [`OutputTask`].
pub const TASK_OUTPUTS: usize = 4;
/// Entries (states and inputs) of an output row up to which all are kept and each output
/// is walked alone (see [`OutputRows::pack`]): the rigid-body pitch plane's 3 states and
/// 1 wind.
pub const SMALL_ROWS: usize = 4;

/// Rows of the state update with the same nonzero columns of Φ and inputs of Γ0, Γ1.
#[derive(Debug, Clone, PartialEq)]
pub struct StateBlock {
    /// State rows it updates.
    pub rows: Vec<usize>,
    /// States it reads (columns of Φ nonzero at some step in some row).
    pub cols: Vec<usize>,
    /// Wind inputs it reads.
    pub inputs: Vec<usize>,
    /// Where its coefficients start within a step's (see [`StateRows`]).
    pub at: usize,
}

impl StateBlock {
    /// Coefficients per row: Φ's columns, then Γ0 and Γ1 of each input side by side.
    pub fn row_len(&self) -> usize {
        self.cols.len() + 2 * self.inputs.len()
    }
}

/// The state update without its structural zeros: per step k, block by block, row by row,
/// `[Φ_k[row, cols] .., (Γ0_k[row, q], Γ1_k[row, q]) for q in inputs]`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateRows {
    /// The blocks, covering every state row once.
    pub blocks: Vec<StateBlock>,
    /// Packed coefficients, `per_step` per step.
    pub coefs: Vec<f64>,
    /// Coefficients of one step.
    pub per_step: usize,
}

/// The nonzero columns of row `i` of the `rows × cols` row-major matrices `matrices`
/// (one per step, `rows · cols` values apart) at any step.
fn nonzero_columns(matrices: &[f64], rows: usize, cols: usize, i: usize) -> Vec<usize> {
    (0..cols).filter(|&c| matrices.chunks_exact(rows * cols).any(|mk| mk[i * cols + c] != 0.0)).collect()
}

impl StateRows {
    /// From dense per-step Φ_k (n×n), Γ0_k and Γ1_k (n×m), row-major, for `steps` steps.
    pub fn pack(phi: &[f64], gamma0: &[f64], gamma1: &[f64], steps: usize, n: usize, m: usize) -> StateRows {
        let mut blocks: Vec<StateBlock> = Vec::new();
        for i in 0..n {
            let cols = nonzero_columns(phi, n, n, i);
            let mut inputs = nonzero_columns(gamma0, n, m, i);
            inputs.extend(nonzero_columns(gamma1, n, m, i));
            inputs.sort_unstable();
            inputs.dedup();
            match blocks.iter_mut().find(|b| b.cols == cols && b.inputs == inputs) {
                Some(block) => block.rows.push(i),
                None => blocks.push(StateBlock { rows: vec![i], cols, inputs, at: 0 }),
            }
        }
        let mut per_step = 0;
        for block in &mut blocks {
            block.at = per_step;
            per_step += block.rows.len() * block.row_len();
        }
        let mut coefs = Vec::with_capacity(steps * per_step);
        for k in 0..steps {
            let (phi, g0, g1) = (&phi[k * n * n..][..n * n], &gamma0[k * n * m..][..n * m], &gamma1[k * n * m..][..n * m]);
            for block in &blocks {
                for &i in &block.rows {
                    coefs.extend(block.cols.iter().map(|&c| phi[i * n + c]));
                    for &q in &block.inputs {
                        coefs.extend([g0[i * m + q], g1[i * m + q]]);
                    }
                }
            }
        }
        StateRows { blocks, coefs, per_step }
    }

    /// Multiply-adds of one step.
    pub fn multiply_adds(&self) -> usize {
        self.blocks.iter().map(|b| b.rows.len() * b.row_len()).sum()
    }
}

/// Linear outputs with the same nonzero columns of C and inputs of D, walked together.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputTask {
    /// The outputs (at most [`TASK_OUTPUTS`]).
    pub outputs: Vec<usize>,
    /// States they read.
    pub cols: Vec<usize>,
    /// Wind inputs they read.
    pub inputs: Vec<usize>,
    /// Where the task's coefficients start in [`OutputRows::coefs`].
    pub at: usize,
}

impl OutputTask {
    /// Values per output row: C's columns, D's inputs, the offset.
    pub fn row_len(&self) -> usize {
        self.cols.len() + self.inputs.len() + 1
    }

    /// Values per output time: one row per output.
    pub fn per_time(&self) -> usize {
        self.outputs.len() * self.row_len()
    }
}

/// The linear outputs formed as combinations, without their structural zeros: task by
/// task, time by time (so a task's walk over a window reads one stream), output by output,
/// `[C_k[j, cols] .., D_k[j, inputs] .., offset_kj]`.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputRows {
    /// The tasks.
    pub tasks: Vec<OutputTask>,
    /// Packed coefficients.
    pub coefs: Vec<f64>,
    /// Per linear output: its task and place in it (`None`: not formed as a combination).
    pub place: Vec<Option<(usize, usize)>>,
}

impl OutputRows {
    /// From dense output rows `[C (n), D (m), offset]`, output-major (`times` rows per
    /// output), of the linear outputs for which `combined` holds. A model with rows of at
    /// most [`SMALL_ROWS`] entries keeps them all: every task then has the same shape, which
    /// the kernel knows when it is compiled, and that is worth more than a zero skipped.
    /// Its outputs are walked one by one: with so little arithmetic per step, the running
    /// extremes of several outputs cost more registers than the shared loads save (W1's
    /// kernel took 23 % of a run's samples so, 24 % in pairs and 25 % in fours).
    pub fn pack(dense: &[f64], times: usize, n: usize, m: usize, combined: &[bool]) -> OutputRows {
        let row = n + m + 1;
        let nonzero = |j: usize, range: std::ops::Range<usize>| -> Vec<usize> {
            let rows = &dense[j * times * row..(j + 1) * times * row];
            let small = n + m <= SMALL_ROWS;
            range.filter(|&c| small || rows.chunks_exact(row).any(|r| r[c] != 0.0)).collect()
        };
        // Outputs grouped by their structure, in order of first appearance.
        let mut groups: Vec<(Vec<usize>, Vec<usize>, Vec<usize>)> = Vec::new();
        for j in (0..combined.len()).filter(|&j| combined[j]) {
            let (cols, inputs): (Vec<usize>, Vec<usize>) = (nonzero(j, 0..n), nonzero(j, n..n + m));
            let inputs: Vec<usize> = inputs.into_iter().map(|c| c - n).collect();
            match groups.iter_mut().find(|g| g.0 == cols && g.1 == inputs) {
                Some(group) => group.2.push(j),
                None => groups.push((cols, inputs, vec![j])),
            }
        }
        let mut tasks = Vec::new();
        let mut at = 0;
        for (cols, inputs, outputs) in groups {
            let together = if n + m <= SMALL_ROWS { 1 } else { TASK_OUTPUTS };
            for chunk in outputs.chunks(together) {
                let task = OutputTask { outputs: chunk.to_vec(), cols: cols.clone(), inputs: inputs.clone(), at };
                at += times * task.per_time();
                tasks.push(task);
            }
        }
        let mut coefs = Vec::with_capacity(at);
        let mut place = vec![None; combined.len()];
        for (t, task) in tasks.iter().enumerate() {
            for (r, &j) in task.outputs.iter().enumerate() {
                place[j] = Some((t, r));
            }
            for k in 0..times {
                for &j in &task.outputs {
                    let dense_row = &dense[(j * times + k) * row..][..row];
                    coefs.extend(task.cols.iter().map(|&c| dense_row[c]));
                    coefs.extend(task.inputs.iter().map(|&q| dense_row[n + q]));
                    coefs.push(dense_row[n + m]);
                }
            }
        }
        OutputRows { tasks, coefs, place }
    }

    /// The row of output j (which must be placed) at output time k, and its task.
    pub fn row(&self, k: usize, j: usize) -> (&OutputTask, &[f64]) {
        let (t, r) = self.place[j].expect("an output formed as a combination");
        let task = &self.tasks[t];
        let at = task.at + k * task.per_time() + r * task.row_len();
        (task, &self.coefs[at..at + task.row_len()])
    }

    /// Multiply-adds of one output time.
    pub fn multiply_adds(&self) -> usize {
        self.tasks.iter().map(|t| t.outputs.len() * (t.row_len() - 1)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two uncoupled 2-state planes with one input each: two blocks, each reading its own
    /// plane; an entry zero at one step but not the other is kept.
    #[test]
    fn uncoupled_planes_are_two_blocks() {
        let (n, m) = (4, 2);
        let mut phi = vec![0.0; 2 * n * n];
        let (mut g0, mut g1) = (vec![0.0; 2 * n * m], vec![0.0; 2 * n * m]);
        for k in 0..2 {
            for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1), (2, 2), (2, 3), (3, 2), (3, 3)] {
                phi[k * n * n + i * n + j] = 1.0 + (i + j + k) as f64;
            }
            g0[k * n * m + 1 * m] = 0.5;
            g1[k * n * m + 3 * m + 1] = 0.25;
        }
        phi[n * n + 1] = 0.0; // row 0, column 1 is zero at step 1 only
        (g0[0], g1[2 * m + 1]) = (0.1, 0.3); // inputs of rows 0 and 2 at step 0 only
        let s = StateRows::pack(&phi, &g0, &g1, 2, n, m);
        let shape: Vec<_> = s.blocks.iter().map(|b| (b.rows.clone(), b.cols.clone(), b.inputs.clone())).collect();
        assert_eq!(shape, vec![(vec![0, 1], vec![0, 1], vec![0]), (vec![2, 3], vec![2, 3], vec![1])]);
        assert_eq!(s.per_step, 2 * 2 * 4);
        assert_eq!(s.multiply_adds(), 16);
        // Step 1, block 0, row 0: Φ[0,0], Φ[0,1] = 0, Γ0[0,0], Γ1[0,0].
        assert_eq!(&s.coefs[s.per_step..s.per_step + 4], &[2.0, 0.0, 0.0, 0.0]);
        assert_eq!(&s.coefs[s.per_step + 4..s.per_step + 8], &[3.0, 4.0, 0.5, 0.0]);
    }

    /// Outputs group by structure, at most TASK_OUTPUTS per task; outputs not combined
    /// have no place. A small model's rows keep every entry, one output per task.
    #[test]
    fn outputs_group_by_structure() {
        let (n, m, times) = (4, 1, 2);
        let row = n + m + 1;
        let mut dense = vec![0.0; 7 * times * row];
        for j in 0..7 {
            for k in 0..times {
                let r = &mut dense[(j * times + k) * row..][..row];
                if j < 5 {
                    (r[0], r[n]) = (1.0 + j as f64, 0.5);
                } else {
                    r[1] = 2.0;
                    r[n + m] = k as f64;
                }
            }
        }
        let combined = [true, true, true, true, true, true, false];
        let o = OutputRows::pack(&dense, times, n, m, &combined);
        let shape: Vec<_> = o.tasks.iter().map(|t| (t.outputs.clone(), t.cols.clone(), t.inputs.clone())).collect();
        assert_eq!(shape, vec![(vec![0, 1, 2, 3], vec![0], vec![0]), (vec![4], vec![0], vec![0]), (vec![5], vec![1], vec![])]);
        assert_eq!(o.place[6], None);
        assert_eq!(o.row(1, 2).1, &[3.0, 0.5, 0.0]);
        assert_eq!(o.row(1, 5).1, &[2.0, 1.0]);
        assert_eq!(o.multiply_adds(), 4 * 2 + 2 + 1);
        // 3 states and 1 input, only C[·, 0] nonzero: all entries kept all the same.
        let small_dense: Vec<f64> = (0..2 * times * 5).map(|i| if i % 5 == 0 { 1.0 } else { 0.0 }).collect();
        let small = OutputRows::pack(&small_dense, times, 3, 1, &[true; 2]);
        assert_eq!(small.tasks.len(), 2);
        assert!(small.tasks.iter().all(|t| t.outputs.len() == 1 && t.cols == [0, 1, 2] && t.inputs == [0]));
    }
}
