//! The shipped flexible vehicle in both planes (`configs/flex_two_plane.toml`: per plane the
//! rigid body, four bending modes up to 5.6 Hz and an actuator lag) at its default settings,
//! against the reference integrator on an in-plane and a crosswind profile.
//!
//! It has no `[propagator]` table, so the propagator is `auto`; each profile's largest
//! difference from the reference solution must be inside `[validate] tolerance` (1e-4 of each
//! output's peak), the resultant bending moments included, while the fourth-order Magnus
//! step over the paper's 0.5 s subintervals is far outside it on the same model.

use windload::config::{ConfigSource, Setup};
use windload::propagate::Method;
use windload::validate::validate;
use windload::wind::{Coverage, Profile, SpeedLimit};

use std::path::{Path, PathBuf};

/// A file of the repository.
fn repo_path(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(relative)
}

#[test]
fn the_two_plane_flexible_vehicle_is_accurate_at_its_defaults() {
    let setup = Setup::load(ConfigSource::File(repo_path("configs/flex_two_plane.toml"))).unwrap();
    let model = &setup.model;
    assert_eq!((model.n(), model.m(), model.p()), (24, 2, 154), "states, wind inputs, outputs");
    assert_eq!(setup.method, Method::Auto, "no [propagator] table: the default method");
    let resultants = model.outputs.iter().filter(|o| o.quantity == "bending_moment").count();
    assert_eq!(resultants, 50, "a resultant bending moment at every station");

    for wind in ["configs/winds/jet_gust_75mps.csv", "configs/winds/jet_gust_crosswind.csv"] {
        let profile = Profile::read_csv(&repo_path(wind), SpeedLimit::default()).unwrap();
        let plane = windload::wind::plane_wind(&setup.model, &setup.grid, &profile, Coverage::Error, SpeedLimit::default()).unwrap();
        let (_, reports) = validate(&setup, &plane).unwrap();
        let worst = |method: Method| {
            let report = reports.iter().find(|r| r.method == method.name()).expect("every method is reported");
            assert!(report.unavailable.is_none(), "{}: {:?}", method.name(), report.unavailable);
            report.worst()
        };
        let (auto, magnus4) = (worst(Method::Auto), worst(Method::Magnus4));
        println!("{wind}: auto {auto:.3e}, magnus4 over 0.5 s {magnus4:.3e} of the peak");
        assert!(auto <= setup.tolerance, "{wind}: auto {auto:e} above the tolerance {:e}", setup.tolerance);
        assert!(magnus4 > 1e-1, "{wind}: magnus4 {magnus4:e}; the stiff modes should put it far off");
        // The resultants themselves are inside the tolerance, not just the linear outputs.
        let resultant = reports[0]
            .outputs
            .iter()
            .filter(|o| o.quantity == "bending_moment")
            .map(|o| o.history)
            .fold(0.0, f64::max);
        assert!(resultant <= setup.tolerance, "{wind}: resultant bending moment {resultant:e}");
    }
}
