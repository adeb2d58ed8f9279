//! A built [`Propagator`] as bytes and back ([`crate::io::bytes`]), for the vehicle cache
//! of `windload prepare`: every coefficient keeps its bits, so a propagator read back
//! gives the same response, bit for bit, as the one that was built.
//!
//! What is read back is checked for the shape the kernel relies on (lengths and indices
//! in range), so that a file that passed its checksum but was not written by this code
//! is refused instead of indexing out of bounds.

use super::structure::{OutputRows, OutputTask, StateBlock, StateRows};
use super::{BuildReport, Grid, Method, OutputForm, Propagator};
use crate::io::bytes::{Decoder, Encoder, Truncated};

/// Why stored bytes are not a propagator.
#[derive(Debug, Clone, PartialEq)]
pub enum Unstored {
    /// The bytes ran out.
    Truncated,
    /// The bytes read, but not as a propagator: what is wrong.
    Malformed(String),
}

impl From<Truncated> for Unstored {
    fn from(_: Truncated) -> Unstored {
        Unstored::Truncated
    }
}

fn malformed(what: &str) -> Unstored {
    Unstored::Malformed(what.to_string())
}

/// Every method, by its place in [`Method::ALL`].
fn method_code(method: Method) -> usize {
    Method::ALL.iter().position(|&m| m == method).expect("every method is in ALL")
}

fn write_opt_usize(e: &mut Encoder, v: Option<usize>) {
    e.bool(v.is_some());
    e.usize(v.unwrap_or(0));
}

fn read_opt_usize(d: &mut Decoder) -> Result<Option<usize>, Truncated> {
    let some = d.bool()?;
    let v = d.usize()?;
    Ok(some.then_some(v))
}

impl Propagator {
    /// Append this propagator's bytes to `e` (the build time is not kept: it is this
    /// machine's, not the propagator's).
    pub fn store(&self, e: &mut Encoder) {
        let Grid { start_s, step_s, steps } = self.grid;
        e.f64(start_s);
        e.f64(step_s);
        e.usize(steps);
        for size in [self.n, self.m, self.p] {
            e.usize(size);
        }
        e.f64s(&self.altitude_m);
        e.f64s(&self.z0);
        e.seq(&self.state.blocks, |e, b| {
            for indices in [&b.rows, &b.cols, &b.inputs] {
                e.usizes(indices);
            }
            e.usize(b.at);
        });
        e.f64s(&self.state.coefs);
        e.usize(self.state.per_step);
        e.seq(&self.rows.tasks, |e, t| {
            for indices in [&t.outputs, &t.cols, &t.inputs] {
                e.usizes(indices);
            }
            e.usize(t.at);
        });
        e.f64s(&self.rows.coefs);
        e.seq(&self.rows.place, |e, place| {
            write_opt_usize(e, place.map(|p| p.0));
            e.usize(place.map_or(0, |p| p.1));
        });
        e.seq(&self.component_slot, |e, slot| write_opt_usize(e, *slot));
        e.seq(&self.forms, |e, form| {
            let (code, a, b) = match *form {
                OutputForm::Combination => (0, 0, 0),
                OutputForm::State(i) => (1, i, 0),
                OutputForm::Wind(q) => (2, q, 0),
                OutputForm::Resultant(a, b) => (3, a, b),
            };
            for v in [code, a, b] {
                e.usize(v);
            }
        });
        let r = &self.report;
        e.usize(method_code(r.method));
        e.opt_f64(r.max_substeps.map(f64::from));
        e.opt_f64(r.largest_estimate);
        e.opt_f64(r.local_tolerance);
    }

    /// A propagator from the bytes [`Self::store`] wrote, checked for its shape.
    pub fn load(d: &mut Decoder) -> Result<Propagator, Unstored> {
        let grid = Grid { start_s: d.f64()?, step_s: d.f64()?, steps: d.usize()? };
        let (n, m, p) = (d.usize()?, d.usize()?, d.usize()?);
        let altitude_m = d.f64s()?;
        let z0 = d.f64s()?;
        let blocks = d.seq(|d| Ok(StateBlock { rows: d.usizes()?, cols: d.usizes()?, inputs: d.usizes()?, at: d.usize()? }))?;
        let state = StateRows { blocks, coefs: d.f64s()?, per_step: d.usize()? };
        let tasks = d.seq(|d| Ok(OutputTask { outputs: d.usizes()?, cols: d.usizes()?, inputs: d.usizes()?, at: d.usize()? }))?;
        let coefs = d.f64s()?;
        let place = d.seq(|d| {
            let task = read_opt_usize(d)?;
            let row = d.usize()?;
            Ok(task.map(|t| (t, row)))
        })?;
        let rows = OutputRows { tasks, coefs, place };
        let component_slot = d.seq(read_opt_usize)?;
        let forms = d.seq(|d| Ok((d.usize()?, d.usize()?, d.usize()?)))?;
        let forms = forms
            .into_iter()
            .map(|form| match form {
                (0, _, _) => Ok(OutputForm::Combination),
                (1, i, _) if i < n => Ok(OutputForm::State(i)),
                (2, q, _) if q < m => Ok(OutputForm::Wind(q)),
                (3, a, b) if a < p && b < p => Ok(OutputForm::Resultant(a, b)),
                _ => Err(malformed("an output's form")),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let method = *Method::ALL.get(d.usize()?).ok_or_else(|| malformed("the method"))?;
        let max_substeps = d.opt_f64()?.map(|v| v as u32);
        let report = BuildReport { method, max_substeps, largest_estimate: d.opt_f64()?, local_tolerance: d.opt_f64()? };
        let propagator = Propagator { grid, n, m, p, altitude_m, z0, state, rows, component_slot, forms, report, build_s: 0.0 };
        propagator.check_shape()?;
        Ok(propagator)
    }

    /// What [`Self::run`] indexes, in range: every length the grid and the sizes imply,
    /// every block's and task's coefficients inside the packed arrays, every index below
    /// its size.
    fn check_shape(&self) -> Result<(), Unstored> {
        let (n, m, p, times) = (self.n, self.m, self.p, self.times());
        let all_below = |v: &[usize], limit: usize| v.iter().all(|&i| i < limit);
        let ok = |cond: bool, what: &str| if cond { Ok(()) } else { Err(malformed(what)) };
        ok(self.grid.step_s > 0.0 && self.grid.start_s.is_finite(), "the output grid")?;
        ok(self.altitude_m.len() == times && self.z0.len() == n, "the altitudes or the initial state")?;
        let s = &self.state;
        ok(s.coefs.len() == s.per_step.saturating_mul(self.grid.steps), "the state coefficients")?;
        for b in &s.blocks {
            ok(all_below(&b.rows, n) && all_below(&b.cols, n) && all_below(&b.inputs, m), "a state block")?;
            ok(b.at.saturating_add(b.rows.len() * b.row_len()) <= s.per_step, "a state block's coefficients")?;
        }
        ok(s.blocks.iter().map(|b| b.rows.len()).sum::<usize>() == n, "the state blocks")?;
        let p_linear = self.component_slot.len();
        ok(self.forms.len() == p && p_linear <= p && self.rows.place.len() == p_linear, "the outputs")?;
        for t in &self.rows.tasks {
            ok(all_below(&t.outputs, p_linear) && all_below(&t.cols, n) && all_below(&t.inputs, m), "an output task")?;
            ok(t.at.saturating_add(times.saturating_mul(t.per_time())) <= self.rows.coefs.len(), "an output task's rows")?;
        }
        for (j, place) in self.rows.place.iter().enumerate() {
            match place {
                Some((t, r)) => {
                    ok(self.rows.tasks.get(*t).is_some_and(|task| task.outputs.get(*r) == Some(&j)), "an output's place")?
                }
                None => ok(matches!(self.forms[j], OutputForm::State(_) | OutputForm::Wind(_)), "an output's rows")?,
            }
        }
        for form in &self.forms[p_linear..] {
            let OutputForm::Resultant(a, b) = *form else { return Err(malformed("a derived output")) };
            ok(a < p_linear && b < p_linear && self.rows.place[a].is_some() && self.rows.place[b].is_some(), "a resultant")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{ConfigSource, Setup};

    /// Stored and loaded, the propagator gives the same response bit for bit; cut short it
    /// is truncated, and bytes of the wrong shape are malformed, never a panic.
    #[test]
    fn a_stored_propagator_answers_bit_for_bit() {
        let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/saturn_v_rigid.toml");
        let setup = Setup::load(ConfigSource::File(config)).unwrap();
        // Two seconds of the default vehicle's window: every part of the layout, quickly.
        let grid = Grid::new(60.0, 62.0, 0.01).unwrap();
        let built = Propagator::build(&setup.model, grid, &setup.construction(setup.method), setup.z0.clone()).unwrap();
        let mut e = Encoder::default();
        built.store(&mut e);
        let loaded = Propagator::load(&mut Decoder::new(&e.bytes)).unwrap();
        let w: Vec<f64> = (0..built.times() * built.m).map(|k| (k as f64 * 0.37).sin()).collect();
        let run = |p: &Propagator| {
            let mut out = vec![0.0; p.times() * p.p];
            p.run(&w, &mut out);
            out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(run(&built), run(&loaded));
        assert_eq!(loaded.report, built.report);
        assert_eq!(Propagator::load(&mut Decoder::new(&e.bytes[..e.bytes.len() - 1])).err(), Some(Unstored::Truncated));
        // The output count raised by one: the forms no longer match it.
        let mut wrong = e.bytes.clone();
        let at = 3 * 8 + 2 * 8;
        wrong[at] += 1;
        assert!(matches!(Propagator::load(&mut Decoder::new(&wrong)), Err(Unstored::Malformed(_))));
    }
}
