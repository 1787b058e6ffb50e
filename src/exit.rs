//! The exit codes of `bench`.

/// Everything ran and every cell finished.
pub const OK: i32 = 0;
/// At least one cell failed (its error is recorded in runs.jsonl), or a run-time error.
pub const CELL_FAILED: i32 = 1;
/// Bad input: a suite that does not parse or validate, a missing file, a bad flag.
pub const BAD_INPUT: i32 = 2;
