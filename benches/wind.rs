//! Wind generation for W1: a lane group of stochastic members (jet, 1-cosine gust and
//! Dryden turbulence on the 25 m altitude grid), projected on the pitch plane and sampled
//! at the 7,001 output times into the kernel's layout, as a worker does for every group;
//! and the sampling alone.

use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use windload::config::{ConfigSource, Setup};
use windload::propagate::LANES;
use windload::wind::plane_wind;

fn wind(c: &mut Criterion) {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/w1.toml");
    let setup = Setup::load(ConfigSource::File(config)).expect("configs/w1.toml loads");
    let ensemble = setup.ensemble(None, None).expect("the W1 ensemble");
    let prop = setup.propagator(setup.method).unwrap();
    // The trajectory's altitudes located on the ensemble's grid once, as a run does.
    let on_grid = prop.grid_sampling(ensemble.grid().points_m());
    let mut lanes = vec![0.0; prop.times() * prop.m * LANES];
    // Member `index` projected on the pitch plane, as a worker does.
    let plane_wind_of = |index: u64| {
        let member = ensemble.member(index).expect("a member");
        Some(plane_wind(&setup.model, &setup.grid, &member.profile, ensemble.coverage(), ensemble.speed_limit()).expect("covers the flight"))
    };
    let mut index = 0u64;
    let mut group = c.benchmark_group("wind");
    group.throughput(Throughput::Elements(LANES as u64));
    group.bench_function("members + plane winds + sampling (one lane group of W1 winds)", |b| {
        b.iter(|| {
            let winds: [_; LANES] = std::array::from_fn(|_| {
                index = (index + 1) % ensemble.len();
                plane_wind_of(index)
            });
            prop.sample_winds(on_grid.as_ref(), &winds.each_ref().map(Option::as_ref), &mut lanes);
        })
    });
    // The sampling alone: one lane group's plane winds read at the output times.
    let winds: [_; LANES] = std::array::from_fn(|i| plane_wind_of(i as u64));
    group.bench_function("sampling (one lane group of W1 plane winds)", |b| {
        b.iter(|| prop.sample_winds(on_grid.as_ref(), &winds.each_ref().map(Option::as_ref), &mut lanes))
    });
    group.finish();
}

criterion_group!(benches, wind);
criterion_main!(benches);
