//! The envelope reducer: counting one cell's staged values into its bins, the way a
//! worker does for every cell of a block, and reading the percentiles back.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use windload::reduce::envelope::{CellLayout, CellsMut, CountScratch, PILOT_WINDS, Pending, levels};
use windload::schema::Extreme;

fn reduce(c: &mut Criterion) {
    let percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865];
    let winds = 100_000u64;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let normal = Normal::new(1e6, 3e5).unwrap();
    let mut sample = |n: usize| -> Vec<f64> { (0..n).map(|_| normal.sample(&mut rng)).collect() };
    // One maximum cell and one minimum cell, as in every window of every envelope output.
    let pilot = sample(PILOT_WINDS as usize);
    let layout = CellLayout::from_pilot(vec![pilot.clone(), pilot], &percentiles, winds);
    // Fresh values each time (a pool larger than what a branch predictor could learn).
    let staged: Vec<Vec<f64>> = (0..64).map(|_| sample(1024)).collect();
    let mut counts = layout.empty();
    let mut pending = Pending::new(&layout);
    let mut two = CellsMut::new(&mut counts, &mut pending);
    let mut scratch = CountScratch::default();
    let mut group = c.benchmark_group("reduce");
    group.throughput(Throughput::Elements(2 * 1024));
    let mut next = 0;
    group.bench_function("count (1024 values into a max and a min cell)", |b| {
        b.iter(|| {
            next = (next + 1) % staged.len();
            two.count(&layout, 0, &staged[next], &mut scratch);
            two.count(&layout, 1, &staged[next], &mut scratch);
        })
    });
    two.add_held(&layout);
    // All of W1's 8,400 cells (280 windows × 15 outputs × {max, min}), each counting a
    // block's 1,024 values: the layout and counters no longer fit in cache.
    let cells = 8400;
    let pilots: Vec<Vec<f64>> = (0..cells).map(|_| sample(PILOT_WINDS as usize)).collect();
    let all = CellLayout::from_pilot(pilots, &percentiles, winds);
    let block: Vec<Vec<f64>> = (0..cells).map(|_| sample(1024)).collect();
    let mut all_counts = all.empty();
    let mut all_pending = Pending::new(&all);
    let mut every = CellsMut::new(&mut all_counts, &mut all_pending);
    group.throughput(Throughput::Elements((cells * 1024) as u64));
    group.sample_size(10);
    group.bench_function("count (a block of 1024 winds into 8400 cells)", |b| {
        b.iter(|| {
            for (cell, values) in block.iter().enumerate() {
                every.count(&all, cell, values, &mut scratch);
            }
        })
    });
    // A stage of 64 winds (four lane groups) into each of those cells, as on a model whose
    // cells leave room for no more: each cell holds the values inside its brackets back.
    let stage: Vec<&[f64]> = block.iter().map(|values| &values[..64]).collect();
    group.throughput(Throughput::Elements((cells * 64) as u64));
    group.bench_function("count (a stage of 64 winds into 8400 cells)", |b| {
        b.iter(|| {
            for (cell, values) in stage.iter().enumerate() {
                every.count(&all, cell, values, &mut scratch);
            }
        })
    });
    group.finish();
    let n = counts.cell_counts(&layout, 0).iter().sum::<u64>().max(1);
    let levels = levels(&percentiles, Extreme::Max);
    c.bench_function("reduce/quantiles (one cell, 5 levels)", |b| {
        b.iter(|| layout.quantiles(0, &counts, n, [-1e9, 1e9], &levels))
    });
}

criterion_group!(benches, reduce);
criterion_main!(benches);
