//! One module per subcommand.

pub mod bench;
pub mod forces;
pub mod lattice;
pub mod potential;
pub mod run;
