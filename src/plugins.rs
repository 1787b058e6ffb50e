//! Links every plugin crate into the harness. A crate that is never referenced is not linked,
//! and its typetag and inventory registrations would vanish: each one needs a line here.

use mecbench_learners as _;
use mecbench_random_order as _;
use mecbench_schedulers as _;
use mecbench_trajectories as _;

/// Does nothing; calling it from a test binary makes sure this module (and with it every plugin
/// crate) is linked in.
pub fn linked() {}
