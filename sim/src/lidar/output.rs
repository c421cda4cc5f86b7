//! A scan's points, written once where they belong by tasks that finish in any order.
//!
//! Task `c` owns the slots `[c * per_task, (c + 1) * per_task)` of the buffer (its points never
//! outnumber its rays) and writes its points at their start. As soon as tasks `0..=c` have all
//! finished, task c's points are moved down to follow those of task c - 1, while they are
//! still in cache: in task order, so a move only ever lands on slots of tasks already moved,
//! never on a region still being written.

use super::scan::Point;
use std::mem::MaybeUninit;
use std::sync::Mutex;

pub struct Ordered {
    base: *mut MaybeUninit<Point>,
    per_task: usize,
    tasks: usize,
    state: Mutex<State>,
}

// SAFETY: tasks write disjoint regions through `region`; the moves happen under the lock, onto
// slots that no running task owns (see the module comment).
unsafe impl Sync for Ordered {}
unsafe impl Send for Ordered {}

struct State {
    /// Points of each finished task not yet moved (None while it runs).
    done: Vec<Option<usize>>,
    /// Tasks `0..next` are moved; their points fill `[0, len)`.
    next: usize,
    len: usize,
}

impl Ordered {
    /// `buffer` is cleared and given room for `tasks * per_task` points.
    pub fn new(buffer: &mut Vec<Point>, tasks: usize, per_task: usize) -> Ordered {
        buffer.clear();
        buffer.reserve(tasks * per_task);
        let base = buffer.spare_capacity_mut().as_mut_ptr();
        Ordered { base, per_task, tasks, state: Mutex::new(State { done: vec![None; tasks], next: 0, len: 0 }) }
    }

    /// Task c's region.
    ///
    /// # Safety
    /// Called once per task, by the task that owns it, before `finish(c, ..)`.
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn region(&self, c: usize) -> &mut [MaybeUninit<Point>] {
        assert!(c < self.tasks);
        std::slice::from_raw_parts_mut(self.base.add(c * self.per_task), self.per_task)
    }

    /// Task c wrote `n` points at the start of its region (and no longer touches it).
    pub fn finish(&self, c: usize, n: usize) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.done[c] = Some(n);
        while s.next < self.tasks {
            let Some(n) = s.done[s.next] else { break };
            let from = s.next * self.per_task;
            if from != s.len {
                // SAFETY: both ranges lie in the capacity; the source holds n initialised
                // points of a finished task, the destination only slots of moved tasks and of
                // this one (`copy` allows the overlap). Point is Copy.
                unsafe { std::ptr::copy(self.base.add(from), self.base.add(s.len), n) };
            }
            s.len += n;
            s.next += 1;
        }
    }

    /// The number of points, once every task has finished.
    pub fn len(&self) -> usize {
        let s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert_eq!(s.next, self.tasks, "every task finishes before the points are read");
        s.len
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_come_out_in_task_order_whatever_order_tasks_finish() {
        let (tasks, per) = (9, 5);
        let mut buf = Vec::new();
        let out = Ordered::new(&mut buf, tasks, per);
        let order = [4, 0, 8, 1, 2, 7, 3, 6, 5];
        for &c in &order {
            let region = unsafe { out.region(c) };
            let n = c % 4 + (c == 8) as usize;
            for (k, slot) in region.iter_mut().take(n).enumerate() {
                slot.write(Point { xyz: [c as f32, k as f32, 0.0], intensity: 0.0, t: 0.0, ring: 0, object: 0 });
            }
            out.finish(c, n);
        }
        let len = out.len();
        unsafe { buf.set_len(len) };
        let want: Vec<(f32, f32)> = (0..tasks).flat_map(|c| (0..c % 4 + (c == 8) as usize).map(move |k| (c as f32, k as f32))).collect();
        assert_eq!(buf.iter().map(|p| (p.xyz[0], p.xyz[1])).collect::<Vec<_>>(), want);
    }
}
