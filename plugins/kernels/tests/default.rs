//! A kernel that runs before any [`mecbench_kernels::select`] fixes the process's kernels to
//! [`Kernels::for_run`]`(false)`; a later selection of other kernels is refused. A test binary
//! of its own, since the choice is process-wide.

use mecbench_kernels::{cpu, select, selected, Kernels, KernelsFixed};

#[test]
fn the_first_kernel_fixes_the_default_choice() {
    // 2 (0 + 1 + ... + 18) = 342, exact in f32.
    let a: Vec<f32> = (0..19).map(|i| i as f32).collect();
    assert_eq!(cpu::dot(&a, &[2.0; 19]), 342.0);
    let default = Kernels::for_run(false);
    assert_eq!(selected(), default);
    assert_eq!(select(default), Ok(()));
    let other = Kernels {
        exact: !default.exact,
        ..default
    };
    assert_eq!(
        select(other),
        Err(KernelsFixed {
            now: default,
            asked: other
        })
    );
    assert_eq!(selected(), default);
}
