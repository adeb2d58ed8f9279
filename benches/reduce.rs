//! The envelope reducer: counting one cell's staged values into its bins, the way a
//! worker does for every cell of a block, and reading the percentiles back.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use windload::batch::envelope::{CellLayout, PILOT_WINDS, levels};

fn reduce(c: &mut Criterion) {
    let percentiles = [0.5, 0.9, 0.95, 0.99, 0.99865];
    let winds = 100_000u64;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let normal = Normal::new(1e6, 3e5).unwrap();
    let mut sample = |n: usize| -> Vec<f64> { (0..n).map(|_| normal.sample(&mut rng)).collect() };
    // One maximum cell and one minimum cell, as in every window of every envelope output.
    let pilot = sample(PILOT_WINDS as usize);
    let layout = CellLayout::from_pilot(&mut [pilot.clone(), pilot], &percentiles, winds);
    let staged = sample(1024);
    let mut counts = layout.empty();
    let mut group = c.benchmark_group("reduce");
    group.throughput(Throughput::Elements(2 * staged.len() as u64));
    group.bench_function("push_all (1024 values into a max and a min cell)", |b| {
        b.iter(|| {
            layout.push_all(0, &staged, &mut counts);
            layout.push_all(1, &staged, &mut counts);
        })
    });
    group.finish();
    let n = (counts.counts.iter().map(|&c| c as u64).sum::<u64>() / 2).max(1);
    let levels = levels(&percentiles, false);
    c.bench_function("reduce/quantiles (one cell, 5 levels)", |b| {
        b.iter(|| layout.quantiles(0, &counts, n, [-1e9, 1e9], &levels))
    });
}

criterion_group!(benches, reduce);
criterion_main!(benches);
