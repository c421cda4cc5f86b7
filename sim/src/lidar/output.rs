//! A scan's points, written once where they belong by tasks that finish in any order.
//!
//! Task `c` owns the slots `[c * per_task, (c + 1) * per_task)` of the buffer (its points never
//! outnumber its rays). A task that starts when tasks `0..c` are all moved (always so on one
//! thread, or when each thread casts a scan of its own) writes its points straight to their
//! final place, right after those of task c - 1: the `per_task` slots from there lie in moved
//! tasks' and its own. Any other task's worker writes into a small buffer of its own and
//! submits it: copied straight after task c - 1's points if those are all moved by then, else
//! to the start of task c's slots, and as soon as tasks `0..=c` have all finished they are
//! moved down to follow those of task c - 1, while still in cache: in task order, so a move
//! only ever lands on slots of tasks already moved, never on slots a task still owns.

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
// SAFETY: the raw buffer pointer is only written as above; moving it to another thread changes
// nothing about who writes where.
unsafe impl Send for Ordered {}

struct State {
    /// Points of each finished task not yet moved (None while it runs).
    done: Vec<Option<usize>>,
    /// Tasks `0..next` are moved; their points fill `[0, len)`.
    next: usize,
    len: usize,
    /// The task writing straight into `[len, len + per_task)`, if any (it is task `next`).
    direct: Option<usize>,
}

/// Where a task writes its points: straight into the scan (`Ordered::claim` said so), or into
/// its worker's own buffer, submitted when done.
pub enum Destination<'a> {
    Direct(&'a mut [MaybeUninit<Point>]),
    Own,
}

impl Ordered {
    /// `buffer` is cleared and given room for `tasks * per_task` points.
    pub fn new(buffer: &mut Vec<Point>, tasks: usize, per_task: usize) -> Ordered {
        buffer.clear();
        buffer.reserve(tasks * per_task);
        let base = buffer.spare_capacity_mut().as_mut_ptr();
        Ordered {
            base,
            per_task,
            tasks,
            state: Mutex::new(State { done: vec![None; tasks], next: 0, len: 0, direct: None }),
        }
    }

    /// Where task c (not yet submitted) writes: straight into the scan when tasks `0..c` are
    /// all moved, then it must be finished with `submit_direct`; else into its own buffer,
    /// finished with `submit`.
    pub fn claim(&self, c: usize) -> Destination<'_> {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert!(
            c < self.tasks && s.done[c].is_none() && c >= s.next && s.direct.is_none_or(|d| d != c),
            "task {c} claimed after it finished"
        );
        if s.next != c {
            return Destination::Own;
        }
        s.direct = Some(c);
        // SAFETY: [len, len + per_task) lies in the capacity (len <= c * per_task) and holds
        // only slots of moved tasks and of task c; `next` stays at c until c submits, so no
        // move lands there meanwhile, and every other running task c' > c writes only its own
        // slots, from (c + 1) * per_task >= len + per_task.
        Destination::Direct(unsafe {
            std::slice::from_raw_parts_mut(self.base.add(s.len), self.per_task)
        })
    }

    /// Task c, which `claim` sent straight into the scan, wrote its first `n` slots.
    pub fn submit_direct(&self, c: usize, n: usize) {
        assert!(n <= self.per_task);
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert!(s.direct == Some(c) && s.next == c, "task {c} was not claimed for direct writes");
        s.direct = None;
        s.len += n;
        s.next += 1;
        self.move_finished(&mut s);
    }

    /// Task c's points, written by its worker into a buffer of its own (hot in cache, so the
    /// per-point stores never miss): copied straight to their final place when tasks `0..c`
    /// are all moved (always so on one thread), else into task c's own slots, to be moved
    /// once its predecessors finish. Each task is submitted once; at most `per_task` points.
    pub fn submit(&self, c: usize, points: &[Point]) {
        assert!(c < self.tasks && points.len() <= self.per_task);
        let n = points.len();
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert!(
            s.done[c].is_none() && c >= s.next && s.direct != Some(c),
            "task {c} submitted twice"
        );
        let at = if s.next == c { s.len } else { c * self.per_task };
        // SAFETY: [at, at + n) lies in the capacity and holds only slots of moved tasks and of
        // task c (at <= c * per_task, n <= per_task): no other task writes there, and no
        // moved point lies at or beyond s.len. The source is another buffer.
        unsafe {
            std::ptr::copy_nonoverlapping(
                points.as_ptr() as *const MaybeUninit<Point>,
                self.base.add(at),
                n,
            )
        };
        if s.next == c {
            s.len += n;
            s.next += 1;
        } else {
            s.done[c] = Some(n);
        }
        self.move_finished(&mut s);
    }

    /// Move the finished tasks that follow the moved ones down into place, in task order.
    fn move_finished(&self, s: &mut State) {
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

    /// Whether no points were written, once every task has finished.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The number of points, once every task has finished.
    pub fn len(&self) -> usize {
        let s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        assert_eq!(s.next, self.tasks, "every task finishes before the points are read");
        s.len
    }
}

/// `dst = src` with non-temporal stores where the CPU has them (x86-64: SSE2): the scan's
/// lines are written whole, without first being read into the cache. Call `fence` before
/// anything else reads them (e.g. before `Ordered::submit_direct`).
pub fn stream(dst: &mut [MaybeUninit<Point>], src: &[Point]) {
    assert_eq!(dst.len(), src.len());
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128i, _mm_loadu_si128, _mm_stream_si128};
        const _: () = assert!(std::mem::size_of::<Point>() == 32);
        if (dst.as_ptr() as usize).is_multiple_of(16) {
            let (d, s) = (dst.as_mut_ptr() as *mut __m128i, src.as_ptr() as *const __m128i);
            // SAFETY: both ranges hold 2 * len 16-byte blocks, dst is 16-byte aligned; SSE2 is
            // part of x86-64.
            unsafe {
                for i in 0..2 * src.len() {
                    _mm_stream_si128(d.add(i), _mm_loadu_si128(s.add(i)));
                }
            }
            return;
        }
    }
    for (d, s) in dst.iter_mut().zip(src) {
        d.write(*s);
    }
}

/// Orders the `stream` stores before what follows (x86-64: `sfence`; nothing elsewhere).
pub fn fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86-64.
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn submit_in(
        order: &[usize],
        tasks: usize,
        per: usize,
        count: impl Fn(usize) -> usize,
    ) -> Vec<(f32, f32)> {
        let mut buf = Vec::new();
        let out = Ordered::new(&mut buf, tasks, per);
        for &c in order {
            let pts: Vec<Point> = (0..count(c))
                .map(|k| Point {
                    xyz: [c as f32, k as f32, 0.0],
                    intensity: 0.0,
                    t: 0.0,
                    ring: 0,
                    object: 0,
                })
                .collect();
            out.submit(c, &pts);
        }
        let len = out.len();
        // SAFETY: every task has finished: the first `len` points are written, in order.
        unsafe { buf.set_len(len) };
        buf.iter().map(|p| (p.xyz[0], p.xyz[1])).collect()
    }

    #[test]
    fn points_come_out_in_task_order_whatever_order_tasks_finish() {
        let (tasks, per) = (9, 5);
        let count = |c: usize| c % 4 + (c == 8) as usize;
        let want: Vec<(f32, f32)> =
            (0..tasks).flat_map(|c| (0..count(c)).map(move |k| (c as f32, k as f32))).collect();
        // Out of order (copies into own slots, moves later), in order (straight to the final
        // place), reversed, and full tasks.
        assert_eq!(submit_in(&[4, 0, 8, 1, 2, 7, 3, 6, 5], tasks, per, count), want);
        assert_eq!(submit_in(&(0..tasks).collect::<Vec<_>>(), tasks, per, count), want);
        assert_eq!(submit_in(&(0..tasks).rev().collect::<Vec<_>>(), tasks, per, count), want);
        let full: Vec<(f32, f32)> =
            (0..tasks).flat_map(|c| (0..per).map(move |k| (c as f32, k as f32))).collect();
        assert_eq!(submit_in(&[1, 0, 3, 2, 5, 4, 8, 7, 6], tasks, per, |_| per), full);
    }

    /// Tasks that start with all before them moved write straight into the scan, the others
    /// into their own buffers; interleaved as two threads would, the points still come out in
    /// task order, and a direct task's slots are never touched by the others.
    #[test]
    fn direct_and_buffered_tasks_interleave_in_order() {
        let (tasks, per) = (6, 4);
        let count = |c: usize| [4, 1, 0, 3, 4, 2][c];
        let pts = |c: usize| {
            (0..count(c))
                .map(|k| Point {
                    xyz: [c as f32, k as f32, 0.0],
                    intensity: 0.0,
                    t: 0.0,
                    ring: 0,
                    object: 0,
                })
                .collect::<Vec<_>>()
        };
        let mut buf = Vec::new();
        let out = Ordered::new(&mut buf, tasks, per);
        // Task 0 starts direct; task 1 starts while 0 runs (buffered) and finishes first.
        let Destination::Direct(d0) = out.claim(0) else { panic!("task 0 is first") };
        let Destination::Own = out.claim(1) else { panic!("task 1 starts while 0 runs") };
        out.submit(1, &pts(1));
        stream(&mut d0[..count(0)], &pts(0));
        fence();
        out.submit_direct(0, count(0));
        // Task 2 starts with 0 and 1 moved: direct (and empty); then 3 direct; 4 buffered
        // while 3 runs; 5 buffered, submitted before 4.
        let Destination::Direct(_) = out.claim(2) else { panic!("tasks 0 and 1 are moved") };
        out.submit_direct(2, 0);
        let Destination::Direct(d3) = out.claim(3) else { panic!("task 3 follows moved tasks") };
        let Destination::Own = out.claim(4) else { panic!("task 4 starts while 3 runs") };
        let Destination::Own = out.claim(5) else { panic!("task 5 starts while 3 runs") };
        out.submit(5, &pts(5));
        for (d, p) in d3.iter_mut().zip(pts(3)) {
            d.write(p);
        }
        out.submit_direct(3, count(3));
        out.submit(4, &pts(4));
        let len = out.len();
        // SAFETY: every task has finished: the first `len` points are written, in order.
        unsafe { buf.set_len(len) };
        let got: Vec<(f32, f32)> = buf.iter().map(|p| (p.xyz[0], p.xyz[1])).collect();
        let want: Vec<(f32, f32)> =
            (0..tasks).flat_map(|c| (0..count(c)).map(move |k| (c as f32, k as f32))).collect();
        assert_eq!(got, want);
    }

    #[test]
    #[should_panic(expected = "task 1 submitted twice")]
    fn a_task_submitted_twice_panics() {
        let mut buf = Vec::new();
        let out = Ordered::new(&mut buf, 3, 2);
        out.submit(1, &[]);
        out.submit(1, &[]);
    }
}
