//! gaitopt as a library: the code of the `gait` command line ([`cli`]), also called by the Python package
//! (`python/`) through [`cli::api`], so that both compute and write the same.

mod check;
pub mod cli;
mod report;
