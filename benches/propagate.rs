//! The propagation kernel on W1 (the reference vehicle: 10-150 s every 0.02 s, 7,001
//! output times, 19 outputs, envelopes on 15 of them on 0.5 s windows) and on W2 (the
//! two-plane flexible vehicle on the same grid: 24 states, 154 outputs, 152 envelopes);
//! and the setup of the two-plane flexible vehicle (24 states, 154 outputs, 14,000 output
//! steps): reading its tables and building its propagator at the defaults.

use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use windload::config::{ConfigSource, Setup};
use windload::propagate::{GROUPS, LANES, LaneBuffers};

fn kernel(c: &mut Criterion) {
    for name in ["w1", "w2"] {
        let config = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{name}.toml"));
        let setup = Setup::load(ConfigSource::File(config)).expect("the benchmark configs load");
        let prop = setup.propagator(setup.method).unwrap();
        let envelopes: Vec<usize> = setup.run.envelope_outputs.clone();
        let mut slot = vec![None; prop.p];
        for (e, &j) in envelopes.iter().enumerate() {
            slot[j] = Some(e);
        }
        let mut buf = LaneBuffers::new(&prop, envelopes.len(), setup.run.envelope_steps);
        let mut windows = vec![0.0; GROUPS * buf.windows_len()];
        for (i, w) in buf.winds_mut().iter_mut().enumerate() {
            *w = 10.0 * ((i / LANES) as f64 * 0.01).sin();
        }
        let mut group = c.benchmark_group(format!("propagate {name}"));
        // One lane group alone, and the groups a worker runs together (sharing each
        // window's coefficients while they are in cache).
        for groups in [1, GROUPS] {
            group.throughput(Throughput::Elements((groups * LANES) as u64));
            let label = format!("run_lanes ({groups} × LANES winds, {} steps, {} outputs)", prop.times(), prop.p);
            group.bench_function(label, |b| {
                b.iter(|| prop.run_lanes(&slot, envelopes.len(), setup.run.envelope_steps, groups, &mut buf, &mut windows))
            });
        }
        group.finish();
    }
}

fn setup(c: &mut Criterion) {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/flex_two_plane.toml");
    let setup = Setup::load(ConfigSource::File(config.clone())).expect("configs/flex_two_plane.toml loads");
    let mut group = c.benchmark_group("setup");
    group.sample_size(10);
    group.bench_function("read configs/flex_two_plane.toml and its tables", |b| {
        b.iter(|| Setup::load(ConfigSource::File(config.clone())).expect("loads"))
    });
    group.bench_function("build its propagator (auto)", |b| b.iter(|| setup.propagator(setup.method).expect("builds")));
    group.finish();
}

criterion_group!(benches, kernel, setup);
criterion_main!(benches);
