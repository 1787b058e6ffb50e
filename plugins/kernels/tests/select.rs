//! [`mecbench_kernels::select`] fixes the process's kernels once: a test binary of its own,
//! since the selection is process-wide (one test, so that no other test's kernel fixes it
//! first). `tests/default.rs` shows the other way a choice is fixed: a kernel that runs first.

use mecbench_kernels::{select, selected, Kernels, KernelsFixed};

#[test]
fn a_selection_holds_for_the_process_and_another_is_refused() {
    // The reproducible mode's kernels with the SSE lanes: exact products, whatever the CPU.
    let a = Kernels::for_run(true).narrow();
    let b = Kernels { exact: false, ..a };
    assert_ne!(a, b);
    assert_eq!(select(a), Ok(()));
    assert_eq!(select(a), Ok(()), "the same choice again is fine");
    assert_eq!(select(b), Err(KernelsFixed { now: a, asked: b }));
    assert_eq!(selected(), a, "a refused selection changes nothing");
}
