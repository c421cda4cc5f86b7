//! A scan's points, written once where they belong by tasks that finish in any order.
//!
//! Task `c` owns the slots `[c * per_task, (c + 1) * per_task)` of the buffer (its points never
//! outnumber its rays). A task's worker writes its points into a small buffer of its own and
//! submits them: if tasks `0..c` are all moved they are copied straight after those of task
//! c - 1, else to the start of task c's slots, and as soon as tasks `0..=c` have all finished
//! they are moved down to follow those of task c - 1, while still in cache: in task order, so
//! a move only ever lands on slots of tasks already moved, never on slots a task still owns.

use super::scan::Point;
use std::mem::MaybeUninit;
use std::sync::Mutex;

pub struct Ordered {
    base: *mut MaybeUninit<Point>,
    per_task: usize,
    tasks: usize,
    state: Mutex<State>,
}

// SAFETY: all writes to the buffer happen in `submit`, under the lock, onto slots of moved tasks
// or of the submitting task (see the module comment).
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

    /// Task c's points, written by its worker into a buffer of its own (hot in cache, so the
    /// per-point stores never miss): copied straight to their final place when tasks `0..c`
    /// are all moved (always so on one thread), else into task c's own slots, to be moved
    /// once its predecessors finish. Each task is submitted once; at most `per_task` points.
    pub fn submit(&self, c: usize, points: &[Point]) {
        assert!(c < self.tasks && points.len() <= self.per_task);
        let n = points.len();
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert!(s.done[c].is_none() && c >= s.next, "task {c} submitted twice");
        let at = if s.next == c { s.len } else { c * self.per_task };
        // SAFETY: [at, at + n) lies in the capacity and holds only slots of moved tasks and of
        // task c (at <= c * per_task, n <= per_task): no other task writes there, and no
        // moved point lies at or beyond s.len. The source is another buffer.
        unsafe { std::ptr::copy_nonoverlapping(points.as_ptr() as *const MaybeUninit<Point>, self.base.add(at), n) };
        if s.next == c {
            s.len += n;
            s.next += 1;
        } else {
            s.done[c] = Some(n);
        }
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

    fn submit_in(order: &[usize], tasks: usize, per: usize, count: impl Fn(usize) -> usize) -> Vec<(f32, f32)> {
        let mut buf = Vec::new();
        let out = Ordered::new(&mut buf, tasks, per);
        for &c in order {
            let pts: Vec<Point> = (0..count(c)).map(|k| Point { xyz: [c as f32, k as f32, 0.0], intensity: 0.0, t: 0.0, ring: 0, object: 0 }).collect();
            out.submit(c, &pts);
        }
        let len = out.len();
        unsafe { buf.set_len(len) };
        buf.iter().map(|p| (p.xyz[0], p.xyz[1])).collect()
    }

    #[test]
    fn points_come_out_in_task_order_whatever_order_tasks_finish() {
        let (tasks, per) = (9, 5);
        let count = |c: usize| c % 4 + (c == 8) as usize;
        let want: Vec<(f32, f32)> = (0..tasks).flat_map(|c| (0..count(c)).map(move |k| (c as f32, k as f32))).collect();
        // Out of order (copies into own slots, moves later), in order (straight to the final
        // place), reversed, and full tasks.
        assert_eq!(submit_in(&[4, 0, 8, 1, 2, 7, 3, 6, 5], tasks, per, count), want);
        assert_eq!(submit_in(&(0..tasks).collect::<Vec<_>>(), tasks, per, count), want);
        assert_eq!(submit_in(&(0..tasks).rev().collect::<Vec<_>>(), tasks, per, count), want);
        let full: Vec<(f32, f32)> = (0..tasks).flat_map(|c| (0..per).map(move |k| (c as f32, k as f32))).collect();
        assert_eq!(submit_in(&[1, 0, 3, 2, 5, 4, 8, 7, 6], tasks, per, |_| per), full);
    }

    #[test]
    #[should_panic]
    fn a_task_submitted_twice_panics() {
        let mut buf = Vec::new();
        let out = Ordered::new(&mut buf, 3, 2);
        out.submit(1, &[]);
        out.submit(1, &[]);
    }
}
