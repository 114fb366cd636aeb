//! A vehicle's `(x, y)` track, as joint simulations record it and plots draw it (`sim` builds
//! it from a trajectory).

/// A trajectory's `(x, y)` track: recorded times and positions, `t` increasing.
#[derive(Clone, Debug)]
pub struct Track {
    pub t: Vec<f64>,
    pub xy: Vec<[f64; 2]>,
}

impl Track {
    /// The scene interval `[t₀, t_end]` (`None` for an empty track).
    pub fn span(&self) -> Option<[f64; 2]> {
        Some([*self.t.first()?, *self.t.last()?])
    }

    /// Linear interpolation at `t` inside the span (clamped to the ends).
    pub fn at(&self, t: f64) -> [f64; 2] {
        let n = self.t.len();
        if n == 1 || t <= self.t[0] {
            return self.xy[0];
        }
        if t >= self.t[n - 1] {
            return self.xy[n - 1];
        }
        // The last k with t_k ≤ t.
        let k = self.t.partition_point(|&s| s <= t).saturating_sub(1).min(n - 2);
        let (t0, t1) = (self.t[k], self.t[k + 1]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let (p, q) = (self.xy[k], self.xy[k + 1]);
        [p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])]
    }
}
