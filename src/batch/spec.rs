//! What makes two runs the same run: the engine version, the config and the vehicle tables
//! it names, the master seed, the ensemble size and the block size.
//!
//! Every statistic is a function of these alone (not of threads, scheduling or shards),
//! so a plan records them, every partial carries them (a partial of another run is
//! refused) and every output file's provenance states them. One struct for the three,
//! so that they cannot drift apart.

use super::run::Engine;
use crate::io::Provenance;

/// The identity of a run's results. Its field names are those of `plan.json`, of a
/// partial's header and of the provenance keys, where it is stored field by field.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RunSpec {
    /// Engine version that ran (or planned) it.
    pub engine_version: String,
    /// SHA-256 of the config text.
    pub config_sha256: String,
    /// SHA-256 of the vehicle tables the config names (see [`crate::config::Setup::tables_sha256`]).
    pub tables_sha256: String,
    /// Master seed.
    pub seed: u64,
    /// Ensemble size N.
    pub winds: u64,
    /// Winds per block B.
    pub block_size: u64,
}

impl RunSpec {
    /// The run `engine` does, by this engine version.
    pub fn of(engine: &Engine) -> RunSpec {
        RunSpec {
            engine_version: env!("CARGO_PKG_VERSION").into(),
            config_sha256: engine.setup.sha256.clone(),
            tables_sha256: engine.setup.tables_sha256.clone(),
            seed: engine.ensemble.seed(),
            winds: engine.blocks.winds,
            block_size: engine.blocks.block_size,
        }
    }

    /// The provenance of a file written by `command` for this run of the config
    /// `config_text`: the engine's entries, then the tables' hash, seed, ensemble size and
    /// block size.
    pub fn provenance(&self, command: &str, config_text: &str) -> Provenance {
        let mut prov = Provenance::new(command, &self.config_sha256, config_text);
        prov.push("tables_sha256", &self.tables_sha256);
        prov.push("seed", self.seed);
        prov.push("winds", self.winds);
        prov.push("block_size", self.block_size);
        prov
    }
}
