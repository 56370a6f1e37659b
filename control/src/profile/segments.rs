//! The shared representation: up to 7 constant-jerk segments, integrated exactly.

use super::Sample;

/// Maximum number of segments a profile uses (the 7 phases of an S-curve).
pub(super) const MAX_SEGMENTS: usize = 7;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Segment {
    /// Start time since the plan, s.
    t0: f64,
    /// Duration, s (≥ 0).
    dt: f64,
    /// State at the start.
    p: f64,
    v: f64,
    a: f64,
    /// Constant jerk over the segment.
    j: f64,
}

impl Segment {
    fn at(&self, tau: f64) -> Sample {
        let (p, v, a, j) = (self.p, self.v, self.a, self.j);
        Sample {
            pos: p + tau * (v + tau * (a / 2.0 + tau * j / 6.0)),
            vel: v + tau * (a + tau * j / 2.0),
            acc: a + tau * j,
        }
    }
}

/// A piecewise constant-jerk trajectory; after the last segment it continues at the final velocity with zero
/// acceleration from an exactly prescribed end state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Segments {
    segs: [Segment; MAX_SEGMENTS],
    len: usize,
    start: Sample,
    end_pos: f64,
    end_vel: f64,
    duration: f64,
}

impl Segments {
    /// Starts a trajectory at `(p0, v0)` with zero acceleration.
    pub fn new(p0: f64, v0: f64) -> Self {
        Self {
            segs: [Segment::default(); MAX_SEGMENTS],
            len: 0,
            start: Sample {
                pos: p0,
                vel: v0,
                acc: 0.0,
            },
            end_pos: p0,
            end_vel: v0,
            duration: 0.0,
        }
    }

    fn end_state(&self) -> Sample {
        match self.segs.get(..self.len).and_then(<[Segment]>::last) {
            Some(s) => s.at(s.dt),
            None => self.start,
        }
    }

    /// Appends a segment of `dt` seconds at jerk `j`, starting from the current end state. Zero-length
    /// segments are dropped; more than [`MAX_SEGMENTS`] is a planner bug and is ignored (the end state is
    /// fixed by [`Segments::finish`] anyway).
    pub fn push(&mut self, dt: f64, j: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let s = self.end_state();
        let seg = Segment {
            t0: self.duration,
            dt,
            p: s.pos,
            v: s.vel,
            a: s.acc,
            j,
        };
        if let Some(slot) = self.segs.get_mut(self.len) {
            *slot = seg;
            self.len += 1;
            self.duration += dt;
        }
    }

    /// Appends a constant-acceleration segment (jerk 0 after an acceleration step to `a`): for the trapezoid,
    /// whose acceleration is piecewise constant.
    pub fn push_accel(&mut self, dt: f64, a: f64) {
        if dt.is_nan() || dt <= 0.0 {
            return;
        }
        let s = self.end_state();
        let seg = Segment {
            t0: self.duration,
            dt,
            p: s.pos,
            v: s.vel,
            a,
            j: 0.0,
        };
        if let Some(slot) = self.segs.get_mut(self.len) {
            *slot = seg;
            self.len += 1;
            self.duration += dt;
        }
    }

    /// Fixes the exact end state (`pos`, `vel`, zero acceleration) reached at `duration()`; the integrated
    /// segments arrive there to rounding.
    pub fn finish(&mut self, pos: f64, vel: f64) {
        self.end_pos = pos;
        self.end_vel = vel;
    }

    pub fn duration(&self) -> f64 {
        self.duration
    }

    pub fn end_pos(&self) -> f64 {
        self.end_pos
    }

    pub fn end_vel(&self) -> f64 {
        self.end_vel
    }

    /// The state at `t` seconds since the plan (`t < 0` gives the start state).
    pub fn sample(&self, t: f64) -> Sample {
        if t.is_nan() || t <= 0.0 {
            return self.start;
        }
        if t >= self.duration {
            return Sample {
                pos: self.end_pos + self.end_vel * (t - self.duration),
                vel: self.end_vel,
                acc: 0.0,
            };
        }
        let segs = self.segs.get(..self.len).unwrap_or(&[]);
        let seg = segs.iter().rev().find(|s| s.t0 <= t).or(segs.first());
        seg.map_or(self.start, |s| s.at(t - s.t0))
    }
}
