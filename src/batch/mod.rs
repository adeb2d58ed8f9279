//! The batch engine: plan the ensemble, run its blocks on a worker pool through the one
//! precomputed propagator, reduce, write.

pub mod job;
pub mod plan;
pub mod run;
pub mod outputs;
pub mod partial;
pub mod peaks;
pub mod shard;
pub mod spec;
pub mod until;
