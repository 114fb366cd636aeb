//! Rasterising x–y implicit surfaces into a panel's pixels.
//!
//! A field is sampled on the grid's nodes (`values[[i, j]]` at `(x_i, y_j)`); a pixel is inside
//! when the bilinear interpolant at its centre is `≤ 0`, so shapes are smooth rather than cell
//! staircases. Layers are composited in order onto an RGB buffer: a filled interior blended with
//! the background at some opacity, and a solid outline (the zero level set, about two pixels
//! wide) on the inside pixels within two pixels of an outside one.

use ndarray::ArrayView2;

/// An axis of node coordinates `lo + k·step`, `k = 0..n` (non-periodic).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeAxis {
    pub lo: f64,
    pub step: f64,
    pub n: usize,
}

impl NodeAxis {
    pub fn hi(&self) -> f64 {
        self.lo + self.step * (self.n as f64 - 1.0)
    }
}

/// A field on an `nx × ny` node grid, evaluated between nodes by bilinear interpolation.
pub struct Field<'a> {
    pub values: ArrayView2<'a, f32>,
    pub x: NodeAxis,
    pub y: NodeAxis,
}

impl Field<'_> {
    /// Interpolated value at `(x, y)`; points outside the grid take the nearest edge value.
    pub fn at(&self, x: f64, y: f64) -> f32 {
        let (i, fx) = locate(self.x, x);
        let (j, fy) = locate(self.y, y);
        let i1 = (i + 1).min(self.x.n - 1);
        let j1 = (j + 1).min(self.y.n - 1);
        let v = |a: usize, b: usize| f64::from(self.values[[a, b]]);
        let lo = v(i, j) * (1.0 - fx) + v(i1, j) * fx;
        let hi = v(i, j1) * (1.0 - fx) + v(i1, j1) * fx;
        (lo * (1.0 - fy) + hi * fy) as f32
    }
}

fn locate(axis: NodeAxis, c: f64) -> (usize, f64) {
    if axis.n < 2 {
        return (0, 0.0);
    }
    let u = ((c - axis.lo) / axis.step).clamp(0.0, (axis.n - 1) as f64);
    let i = (u.floor() as usize).min(axis.n - 2);
    (i, u - i as f64)
}

/// An RGB pixel buffer covering the data rectangle `[x0, x1] × [y0, y1]`; row 0 is the top
/// (largest y), as on screen.
pub struct Raster {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<[u8; 3]>,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Raster {
    pub fn new(width: usize, height: usize, x: [f64; 2], y: [f64; 2], background: [u8; 3]) -> Raster {
        Raster {
            width,
            height,
            pixels: vec![background; width * height],
            x0: x[0],
            x1: x[1],
            y0: y[0],
            y1: y[1],
        }
    }

    /// Data coordinates of the centre of pixel `(col, row)`.
    pub fn coords(&self, col: usize, row: usize) -> (f64, f64) {
        let x = self.x0 + (col as f64 + 0.5) / self.width as f64 * (self.x1 - self.x0);
        let y = self.y1 - (row as f64 + 0.5) / self.height as f64 * (self.y1 - self.y0);
        (x, y)
    }

    /// The inside mask of `field` (`≤ 0`), one bool per pixel.
    pub fn mask(&self, field: &Field) -> Vec<bool> {
        let mut m = Vec::with_capacity(self.width * self.height);
        for row in 0..self.height {
            for col in 0..self.width {
                let (x, y) = self.coords(col, row);
                m.push(field.at(x, y) <= 0.0);
            }
        }
        m
    }

    /// Blends `fill` at opacity `alpha` over every inside pixel of `mask`, then paints `outline`
    /// (if any) on inside pixels within two pixels of an outside one.
    pub fn layer(&mut self, mask: &[bool], fill: [u8; 3], alpha: f64, outline: Option<[u8; 3]>) {
        for (p, &inside) in self.pixels.iter_mut().zip(mask) {
            if inside {
                *p = blend(*p, fill, alpha);
            }
        }
        if let Some(line) = outline {
            for row in 0..self.height {
                for col in 0..self.width {
                    if mask[row * self.width + col] && self.touches_outside(mask, col, row) {
                        self.pixels[row * self.width + col] = line;
                    }
                }
            }
        }
    }

    /// Whether an outside pixel lies within two pixels (a square neighbourhood): outlines are
    /// then about two pixels wide, legible at the figures' size.
    fn touches_outside(&self, mask: &[bool], col: usize, row: usize) -> bool {
        let (w, h) = (self.width as i64, self.height as i64);
        for dr in -2i64..=2 {
            for dc in -2i64..=2 {
                let (c, r) = (col as i64 + dc, row as i64 + dr);
                if c >= 0 && r >= 0 && c < w && r < h && !mask[(r * w + c) as usize] {
                    return true;
                }
            }
        }
        false
    }
}

/// `alpha · top + (1 − alpha) · bottom`, per channel.
pub fn blend(bottom: [u8; 3], top: [u8; 3], alpha: f64) -> [u8; 3] {
    let mix =
        |b: u8, t: u8| (alpha * f64::from(t) + (1.0 - alpha) * f64::from(b)).round().clamp(0.0, 255.0) as u8;
    [mix(bottom[0], top[0]), mix(bottom[1], top[1]), mix(bottom[2], top[2])]
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn disk(cx: f64, cy: f64, r: f64) -> (Array2<f32>, NodeAxis, NodeAxis) {
        let ax = NodeAxis { lo: -1.0, step: 0.1, n: 21 };
        let v = Array2::from_shape_fn((21, 21), |(i, j)| {
            let (x, y) = (-1.0 + 0.1 * i as f64, -1.0 + 0.1 * j as f64);
            (((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - r) as f32
        });
        (v, ax, ax)
    }

    #[test]
    fn bilinear_interpolation_is_exact_on_affine_fields() {
        let ax = NodeAxis { lo: 0.0, step: 0.5, n: 5 };
        let v = Array2::from_shape_fn((5, 5), |(i, j)| {
            (2.0 * 0.5 * i as f64 - 3.0 * 0.5 * j as f64 + 1.0) as f32
        });
        let f = Field { values: v.view(), x: ax, y: ax };
        for (x, y) in [(0.3, 1.7), (1.99, 0.01), (0.0, 2.0)] {
            assert!((f64::from(f.at(x, y)) - (2.0 * x - 3.0 * y + 1.0)).abs() < 1e-5, "{x} {y}");
        }
        // Outside the grid: clamped to the edge.
        assert!((f.at(-5.0, 0.0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn disk_mask_has_the_disk_area_and_is_in_the_right_place() {
        let (v, ax, ay) = disk(0.3, -0.2, 0.4);
        let f = Field { values: v.view(), x: ax, y: ay };
        let r = Raster::new(200, 200, [-1.0, 1.0], [-1.0, 1.0], [255; 3]);
        let m = r.mask(&f);
        let frac = m.iter().filter(|&&b| b).count() as f64 / m.len() as f64;
        let expect = std::f64::consts::PI * 0.16 / 4.0;
        assert!((frac - expect).abs() < 0.01, "{frac} vs {expect}");
        // The pixel at the disk's centre (x = 0.3 → col 130; y = -0.2 → row 120) is inside,
        // its mirror image is not.
        assert!(m[120 * 200 + 130]);
        assert!(!m[80 * 200 + 70]);
    }

    #[test]
    fn layers_blend_and_outline() {
        let (v, ax, ay) = disk(0.0, 0.0, 0.5);
        let f = Field { values: v.view(), x: ax, y: ay };
        let mut r = Raster::new(100, 100, [-1.0, 1.0], [-1.0, 1.0], [255; 3]);
        let m = r.mask(&f);
        r.layer(&m, [0, 0, 255], 0.5, Some([0, 0, 0]));
        assert_eq!(r.pixels[50 * 100 + 50], [128, 128, 255]);
        assert_eq!(r.pixels[0], [255, 255, 255]);
        let outline = r.pixels.iter().filter(|&&p| p == [0, 0, 0]).count();
        // Two-pixel ring of radius 25 px: about 2·2π·25 ≈ 314 pixels.
        assert!((200..450).contains(&outline), "{outline}");
        assert_eq!(blend([0, 100, 200], [200, 100, 0], 0.25), [50, 100, 150]);
    }
}
