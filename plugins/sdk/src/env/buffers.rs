//! The GDs' task buffers of one simulator, laid out for the slot's memory traffic: every GD's
//! FIFO is a ring in one shared allocation, and what every slot reads of every GD (its buffered
//! bits, its head task's generation time) sits in one small array beside the rings' bounds, so
//! a slot's scan of the GDs (eligibility, the observation) touches a few cache lines and the
//! rings only where a task is pushed or sent.

/// A task waiting in its GD's buffer.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct BufferedTask {
    pub(super) generated_s: f64,
    pub(super) bits_left: f64,
    pub(super) work_s: f64,
    /// Time this task's bits have been on the air so far (s): its D^G2A once the last bit is
    /// sent. Slots in which its GD does not transmit do not count (env-model.md, step 4).
    pub(super) tx_s: f64,
}

/// What a slot reads of one GD, and where its ring's tasks are.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct GdHead {
    /// The buffer's bits (a running total of the tasks' `bits_left`).
    pub(super) bits: f64,
    /// The head task's generation time (s); meaningless when `len` is 0.
    head_generated_s: f64,
    /// Index of the head task in the GD's ring.
    start: u32,
    /// Tasks in the buffer.
    len: u32,
}

/// Rings' capacity (tasks per GD) at creation; doubled, for every GD at once, when one fills.
const INITIAL_CAPACITY: usize = 8;

/// N GDs' FIFO task buffers.
#[derive(Clone, Debug)]
pub(super) struct GdBuffers {
    heads: Vec<GdHead>,
    /// The rings, interleaved: position `k` of GD `i`'s ring is `tasks[k * n + i]` (n GDs),
    /// its head at position `heads[i].start`. The GDs' tails, which advance at about the same
    /// pace (one task per arrival), then lie near each other: a slot's arrivals write into a
    /// few pages, not one per GD.
    tasks: Vec<BufferedTask>,
    /// Tasks per ring, a power of two.
    cap: usize,
}

impl GdHead {
    /// The head task's generation time, if the buffer holds a task.
    #[inline]
    pub(super) fn head_generated_s(&self) -> Option<f64> {
        (self.len > 0).then_some(self.head_generated_s)
    }
}

impl GdBuffers {
    /// Empty buffers for `n` GDs.
    pub(super) fn new(n: usize) -> GdBuffers {
        GdBuffers {
            heads: vec![GdHead::default(); n],
            tasks: vec![BufferedTask::default(); n * INITIAL_CAPACITY],
            cap: INITIAL_CAPACITY,
        }
    }

    /// Number of GDs.
    pub(super) fn gds(&self) -> usize {
        self.heads.len()
    }

    /// Empties every buffer (the rings keep their capacity).
    pub(super) fn clear(&mut self) {
        for h in &mut self.heads {
            h.bits = 0.0;
            h.start = 0;
            h.len = 0;
        }
    }

    /// Empties GD `i`'s buffer.
    #[cfg(test)]
    pub(super) fn clear_gd(&mut self, i: usize) {
        let h = &mut self.heads[i];
        h.bits = 0.0;
        h.start = 0;
        h.len = 0;
    }

    /// Tasks in GD `i`'s buffer.
    pub(super) fn len(&self, i: usize) -> usize {
        self.heads[i].len as usize
    }

    /// True when GD `i` has no task waiting.
    pub(super) fn is_empty(&self, i: usize) -> bool {
        self.heads[i].len == 0
    }

    /// GD `i`'s buffered bits.
    pub(super) fn bits(&self, i: usize) -> f64 {
        self.heads[i].bits
    }

    /// GD `i`'s buffered bits, to update.
    pub(super) fn bits_mut(&mut self, i: usize) -> &mut f64 {
        &mut self.heads[i].bits
    }

    /// The generation time of GD `i`'s head task, if it has one.
    pub(super) fn head_generated_s(&self, i: usize) -> Option<f64> {
        let h = &self.heads[i];
        (h.len > 0).then_some(h.head_generated_s)
    }

    /// Every GD's figures, in GD order: what the observation reads.
    pub(super) fn heads(&self) -> &[GdHead] {
        &self.heads
    }

    /// Index in `tasks` of the `k`-th task of GD `i`'s ring.
    #[inline]
    fn slot(&self, i: usize, k: usize) -> usize {
        ((self.heads[i].start as usize + k) & (self.cap - 1)) * self.heads.len() + i
    }

    /// GD `i`'s head task, to update in place.
    pub(super) fn front_mut(&mut self, i: usize) -> Option<&mut BufferedTask> {
        if self.heads[i].len == 0 {
            return None;
        }
        let s = self.slot(i, 0);
        Some(&mut self.tasks[s])
    }

    /// GD `i`'s head task.
    pub(super) fn front(&self, i: usize) -> Option<&BufferedTask> {
        (self.heads[i].len > 0).then(|| &self.tasks[self.slot(i, 0)])
    }

    /// GD `i`'s tasks, head first.
    pub(super) fn iter(&self, i: usize) -> impl Iterator<Item = &BufferedTask> + '_ {
        (0..self.len(i)).map(move |k| &self.tasks[self.slot(i, k)])
    }

    /// Appends `task` to GD `i`'s buffer and adds `bits` to its total.
    #[inline]
    pub(super) fn push_back(&mut self, i: usize, task: BufferedTask, bits: f64) {
        if self.heads[i].len as usize == self.cap {
            self.grow();
        }
        let (cap, n) = (self.cap, self.heads.len());
        let h = &mut self.heads[i];
        if h.len == 0 {
            h.head_generated_s = task.generated_s;
        }
        let s = ((h.start + h.len) as usize & (cap - 1)) * n + i;
        h.len += 1;
        h.bits += bits;
        self.tasks[s] = task;
    }

    /// Removes GD `i`'s head task (its bits are the caller's to take off).
    pub(super) fn pop_front(&mut self, i: usize) -> Option<BufferedTask> {
        if self.heads[i].len == 0 {
            return None;
        }
        let task = self.tasks[self.slot(i, 0)];
        let h = &mut self.heads[i];
        h.start = ((h.start as usize + 1) & (self.cap - 1)) as u32;
        h.len -= 1;
        if h.len > 0 {
            let s = self.slot(i, 0);
            self.heads[i].head_generated_s = self.tasks[s].generated_s;
        }
        Some(task)
    }

    /// Where the slot reads and writes next, for [`prefetch`](super::prefetch): the figures
    /// (the whole array) and each GD's next free place in its ring.
    pub(super) fn prefetch(&self) {
        super::prefetch(self.heads.as_ptr(), self.heads.len());
        for i in 0..self.heads.len() {
            let h = &self.heads[i];
            let s = ((h.start + h.len) as usize & (self.cap - 1)) * self.heads.len() + i;
            super::prefetch(self.tasks.as_ptr().wrapping_add(s), 1);
        }
    }

    /// Doubles every ring, each GD's tasks kept in order from its head's position.
    #[cold]
    #[inline(never)]
    fn grow(&mut self) {
        let cap = 2 * self.cap;
        let n = self.heads.len();
        let mut tasks = vec![BufferedTask::default(); n * cap];
        for i in 0..n {
            // Each ring keeps its head's position (mod the new capacity), so that the rings
            // stay aligned with each other.
            let start = self.heads[i].start as usize;
            for k in 0..self.len(i) {
                tasks[((start + k) & (cap - 1)) * n + i] = self.tasks[self.slot(i, k)];
            }
        }
        self.tasks = tasks;
        self.cap = cap;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::collections::VecDeque;

    fn task(x: f64) -> BufferedTask {
        BufferedTask {
            generated_s: x,
            bits_left: 2.0 * x,
            work_s: 3.0 * x,
            tx_s: 4.0 * x,
        }
    }

    #[test]
    fn rings_behave_as_deques_through_growth() {
        // Random pushes and pops on 5 GDs, long enough for the rings to wrap and to double
        // several times (one GD gets most pushes), against a VecDeque per GD.
        let mut rng = crate::SimRng::seed_from_u64(3);
        let mut b = GdBuffers::new(5);
        let mut d: Vec<VecDeque<BufferedTask>> = vec![VecDeque::new(); 5];
        let (mut pushes, mut pops, mut pushes_0) = (0, 0, 0);
        for step in 0..20_000 {
            let i = if rng.random::<f64>() < 0.5 {
                0
            } else {
                rng.random_range(0..5)
            };
            // GD 0 grows over the first half, then drains.
            let push_p = if i == 0 && step < 10_000 { 0.7 } else { 0.45 };
            if rng.random::<f64>() < push_p {
                let t = task(step as f64);
                b.push_back(i, t, 1.0);
                d[i].push_back(t);
                pushes += 1;
                pushes_0 += usize::from(i == 0);
            } else {
                let (x, y) = (b.pop_front(i), d[i].pop_front());
                assert_eq!(x.map(|t| t.generated_s), y.map(|t| t.generated_s));
                pops += usize::from(y.is_some());
            }
            if let Some(t) = b.front_mut(i) {
                t.tx_s += 1.0;
                d[i].front_mut().expect("same length").tx_s += 1.0;
            }
            for (g, dg) in d.iter().enumerate() {
                assert_eq!(b.len(g), dg.len());
                assert_eq!(b.is_empty(g), dg.is_empty());
                assert_eq!(b.head_generated_s(g), dg.front().map(|t| t.generated_s));
                assert_eq!(b.front(g).map(|t| t.tx_s), dg.front().map(|t| t.tx_s));
            }
            if step % 997 == 0 {
                for (g, dg) in d.iter().enumerate() {
                    let x: Vec<[f64; 4]> = b
                        .iter(g)
                        .map(|t| [t.generated_s, t.bits_left, t.work_s, t.tx_s])
                        .collect();
                    let y: Vec<[f64; 4]> = dg
                        .iter()
                        .map(|t| [t.generated_s, t.bits_left, t.work_s, t.tx_s])
                        .collect();
                    assert_eq!(x, y, "GD {g} at step {step}");
                }
            }
        }
        // The checks ran through growth and wrapping.
        assert!(b.cap >= 512, "cap {}", b.cap);
        assert!(pushes > 8_000 && pops > 8_000, "{pushes} {pops}");
        assert_eq!(b.bits(0), pushes_0 as f64);
        b.clear();
        assert!((0..5).all(|g| b.is_empty(g) && b.bits(g) == 0.0));
    }
}
