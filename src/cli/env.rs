//! `bench env SUITE`: the suite's resolved environment and derived figures, then those of each
//! method that has its own `env:`.

use super::load;
use crate::{exit, suite};
use std::path::Path;

/// `bench env`.
pub fn cmd(path: &Path) -> anyhow::Result<i32> {
    let s = load(path)?;
    print!("{}", suite::envinfo::describe(&s.suite.env));
    // A method's own `env:` replaces the suite's for its cells.
    for m in s.suite.methods.iter().filter(|m| m.env.is_some()) {
        println!("\n# method `{}` runs on its own environment", m.name);
        print!("{}", suite::envinfo::describe(s.suite.env_for(m)));
    }
    Ok(exit::OK)
}
