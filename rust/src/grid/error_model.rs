//! The error model of Sec. II-B as a set of pose errors `(dx_mm, dy_mm, dtheta_deg)`: the
//! paper's regular grid (x, y in [-10, 10] mm, theta in [-20, 20] deg, 1 mm / 1 deg steps,
//! 21 x 21 x 41 = 18,081 poses) or random samples (uniform in the box, or Gaussian as in
//! Dex-Net) for Monte Carlo estimates.
//!
//! Grid coordinates are integer-indexed: value = i * step for integer i, never accumulated,
//! so 0 is exactly 0.0 and the paper's -10..10 mm are exact integers. Random samples are
//! counter-based (sample k depends only on `(seed, k)`), so any pose can be generated on any
//! thread and the set is the same for every thread count. No global RNG.

use crate::defaults::{
    GAUSSIAN_SIGMA_THETA_DEG, GAUSSIAN_SIGMA_XY_MM, GRID_THETA_HALF_RANGE_DEG, GRID_THETA_STEP_DEG,
    GRID_XY_HALF_RANGE_MM, GRID_XY_STEP_MM, MAX_POSES,
};
use crate::pipeline::{ErrorFrame, Perturbation};

/// One pose error in the paper's units: translation (mm) along the error frame's x and y axes
/// and rotation (degrees) about its up axis through its centre.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseError {
    pub dx_mm: f64,
    pub dy_mm: f64,
    pub dtheta_deg: f64,
}

impl PoseError {
    pub const ZERO: PoseError = PoseError {
        dx_mm: 0.0,
        dy_mm: 0.0,
        dtheta_deg: 0.0,
    };

    /// The pipeline's perturbation (metres, radians) in `frame`.
    pub fn perturbation(&self, frame: ErrorFrame) -> Perturbation {
        Perturbation::new(
            frame,
            self.dx_mm * 1e-3,
            self.dy_mm * 1e-3,
            self.dtheta_deg.to_radians(),
        )
    }
}

/// One grid axis: the values `i * step` for the integers i with `min <= i * step <= max`
/// (a lattice through 0, so 0 is a sample whenever `min <= 0 <= max`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridAxis {
    pub min: f64,
    pub max: f64,
    pub step: f64,
}

/// Slack (in steps) when deciding whether an end of the range is on the lattice, so that
/// e.g. max = 0.3 with step = 0.1 includes 3 * 0.1.
const LATTICE_SLACK: f64 = 1e-9;

/// Largest |value / step| of a valid axis: beyond 2^53 lattice indices are not exact.
const MAX_LATTICE_INDEX: f64 = 9_007_199_254_740_992.0;

impl GridAxis {
    /// The symmetric axis `[-half_range, half_range]`.
    pub fn symmetric(half_range: f64, step: f64) -> Self {
        GridAxis {
            min: -half_range,
            max: half_range,
            step,
        }
    }

    fn check(&self, name: &str) -> Result<(), String> {
        if !(self.min.is_finite() && self.max.is_finite() && self.step.is_finite()) {
            return Err(format!(
                "{name}: min, max and step must be finite, got {self:?}"
            ));
        }
        if self.step <= 0.0 {
            return Err(format!("{name}: step must be > 0, got {}", self.step));
        }
        if self.min > self.max {
            return Err(format!("{name}: min {} > max {}", self.min, self.max));
        }
        // Lattice indices i = value / step must be exact integers (and fit an i64).
        if (self.min / self.step).abs() > MAX_LATTICE_INDEX
            || (self.max / self.step).abs() > MAX_LATTICE_INDEX
        {
            return Err(format!(
                "{name}: [{}, {}] spans more than 2^53 steps of {} from 0: use a larger step",
                self.min, self.max, self.step
            ));
        }
        if self.is_empty() {
            return Err(format!(
                "{name}: no multiple of step {} in [{}, {}]",
                self.step, self.min, self.max
            ));
        }
        if self.len() > 1_000_000 {
            return Err(format!("{name}: {} values is too many", self.len()));
        }
        Ok(())
    }

    /// Lowest and highest lattice index.
    fn index_range(&self) -> (i64, i64) {
        let lo = (self.min / self.step - LATTICE_SLACK).ceil() as i64;
        let hi = (self.max / self.step + LATTICE_SLACK).floor() as i64;
        (lo, hi)
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        let (lo, hi) = self.index_range();
        // i128: unchecked axes may saturate lo and hi at the i64 limits.
        (hi as i128 - lo as i128 + 1).clamp(0, usize::MAX as i128) as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The k-th value (k = 0 is the lowest): `(lo + k) * step`, exact for integer steps.
    pub fn value(&self, k: usize) -> f64 {
        (self.index_range().0 + k as i64) as f64 * self.step
    }
}

/// How the pose errors are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sampling {
    /// Every point of the grid (x slowest, theta fastest).
    Grid,
    /// `n` samples uniform in the box `[x.min, x.max] x [y.min, y.max] x [theta.min, theta.max]`.
    Uniform { n: usize, seed: u64 },
    /// `n` samples from independent zero-mean Gaussians (Dex-Net's pose-error model),
    /// standard deviations in mm and degrees; not truncated to the box.
    Gaussian {
        n: usize,
        seed: u64,
        sigma_xy_mm: f64,
        sigma_theta_deg: f64,
    },
}

/// The error model: ranges and steps of x, y (mm) and theta (degrees), and the sampling.
/// `Default` is the paper's 21 x 21 x 41 grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorModel {
    pub x_mm: GridAxis,
    pub y_mm: GridAxis,
    pub theta_deg: GridAxis,
    pub sampling: Sampling,
}

impl Default for ErrorModel {
    fn default() -> Self {
        ErrorModel {
            x_mm: GridAxis::symmetric(GRID_XY_HALF_RANGE_MM, GRID_XY_STEP_MM),
            y_mm: GridAxis::symmetric(GRID_XY_HALF_RANGE_MM, GRID_XY_STEP_MM),
            theta_deg: GridAxis::symmetric(GRID_THETA_HALF_RANGE_DEG, GRID_THETA_STEP_DEG),
            sampling: Sampling::Grid,
        }
    }
}

/// splitmix64 finaliser: a statistically good 64-bit mix of a counter.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in (0, 1) (never 0, so `ln` is safe) from stream `(seed, counter)`.
fn unit_open(seed: u64, counter: u64) -> f64 {
    let z = splitmix64(splitmix64(seed) ^ counter.wrapping_mul(0xD1B5_4A32_D192_ED03));
    ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

impl ErrorModel {
    /// A model on the paper's grid ranges with `sampling`.
    pub fn with_sampling(sampling: Sampling) -> Self {
        ErrorModel {
            sampling,
            ..Default::default()
        }
    }

    /// Checks ranges, steps and sample counts (messages name the bad field).
    pub fn validate(&self) -> Result<(), String> {
        self.x_mm.check("x_mm")?;
        self.y_mm.check("y_mm")?;
        self.theta_deg.check("theta_deg")?;
        if self.len() > MAX_POSES {
            return Err(format!(
                "the error model has {} poses, more than the limit of {MAX_POSES}",
                self.len()
            ));
        }
        match self.sampling {
            Sampling::Grid => {}
            Sampling::Uniform { n: 0, .. } => return Err("uniform sampling: n must be >= 1".into()),
            Sampling::Gaussian {
                n,
                sigma_xy_mm,
                sigma_theta_deg,
                ..
            } => {
                if n == 0 {
                    return Err("gaussian sampling: n must be >= 1".into());
                }
                if !(sigma_xy_mm.is_finite()
                    && sigma_xy_mm >= 0.0
                    && sigma_theta_deg.is_finite()
                    && sigma_theta_deg >= 0.0)
                {
                    return Err(format!("gaussian sampling: sigmas must be finite and >= 0, got {sigma_xy_mm}, {sigma_theta_deg}"));
                }
            }
            Sampling::Uniform { .. } => {}
        }
        Ok(())
    }

    /// Gaussian sampling with this crate's default sigmas.
    pub fn gaussian(n: usize, seed: u64) -> Self {
        Self::with_sampling(Sampling::Gaussian {
            n,
            seed,
            sigma_xy_mm: GAUSSIAN_SIGMA_XY_MM,
            sigma_theta_deg: GAUSSIAN_SIGMA_THETA_DEG,
        })
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        match self.sampling {
            Sampling::Grid => self
                .x_mm
                .len()
                .saturating_mul(self.y_mm.len())
                .saturating_mul(self.theta_deg.len()),
            Sampling::Uniform { n, .. } | Sampling::Gaussian { n, .. } => n,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Grid shape `(nx, ny, ntheta)` (None for random sampling).
    pub fn grid_shape(&self) -> Option<(usize, usize, usize)> {
        matches!(self.sampling, Sampling::Grid)
            .then(|| (self.x_mm.len(), self.y_mm.len(), self.theta_deg.len()))
    }

    /// Pose `k` (0 <= k < len). Grid: x slowest, theta fastest. Random: a pure function of
    /// `(seed, k)`.
    pub fn pose(&self, k: usize) -> PoseError {
        match self.sampling {
            Sampling::Grid => {
                let (ny, nt) = (self.y_mm.len(), self.theta_deg.len());
                PoseError {
                    dx_mm: self.x_mm.value(k / (ny * nt)),
                    dy_mm: self.y_mm.value((k / nt) % ny),
                    dtheta_deg: self.theta_deg.value(k % nt),
                }
            }
            Sampling::Uniform { seed, .. } => {
                let u = |axis: &GridAxis, j: u64| {
                    axis.min + (axis.max - axis.min) * unit_open(seed, 3 * k as u64 + j)
                };
                PoseError {
                    dx_mm: u(&self.x_mm, 0),
                    dy_mm: u(&self.y_mm, 1),
                    dtheta_deg: u(&self.theta_deg, 2),
                }
            }
            Sampling::Gaussian {
                seed,
                sigma_xy_mm,
                sigma_theta_deg,
                ..
            } => {
                // Box-Muller on 4 uniforms per sample: three standard normals (the fourth unused).
                let c = 4 * k as u64;
                let (u1, u2, u3, u4) = (
                    unit_open(seed, c),
                    unit_open(seed, c + 1),
                    unit_open(seed, c + 2),
                    unit_open(seed, c + 3),
                );
                let tau = std::f64::consts::TAU;
                let (r1, r2) = ((-2.0 * u1.ln()).sqrt(), (-2.0 * u3.ln()).sqrt());
                PoseError {
                    dx_mm: sigma_xy_mm * r1 * (tau * u2).cos(),
                    dy_mm: sigma_xy_mm * r1 * (tau * u2).sin(),
                    dtheta_deg: sigma_theta_deg * r2 * (tau * u4).cos(),
                }
            }
        }
    }

    /// All poses in order.
    pub fn poses(&self) -> Vec<PoseError> {
        (0..self.len()).map(|k| self.pose(k)).collect()
    }

    /// Index of the unperturbed pose (0, 0, 0) on a grid that contains it.
    pub fn zero_index(&self) -> Option<usize> {
        if !matches!(self.sampling, Sampling::Grid) {
            return None;
        }
        let idx = |a: &GridAxis| {
            let (lo, hi) = a.index_range();
            (lo <= 0 && 0 <= hi).then_some((-lo) as usize)
        };
        let (i, j, l) = (idx(&self.x_mm)?, idx(&self.y_mm)?, idx(&self.theta_deg)?);
        Some((i * self.y_mm.len() + j) * self.theta_deg.len() + l)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_paper_default_size_and_exact_coordinates() {
        let m = ErrorModel::default();
        assert_eq!(m.len(), 18_081);
        assert_eq!(m.grid_shape(), Some((21, 21, 41)));
        let p = m.poses();
        assert_eq!(
            p[0],
            PoseError {
                dx_mm: -10.0,
                dy_mm: -10.0,
                dtheta_deg: -20.0
            }
        );
        assert_eq!(
            p[18_080],
            PoseError {
                dx_mm: 10.0,
                dy_mm: 10.0,
                dtheta_deg: 20.0
            }
        );
        let z = m.zero_index().unwrap();
        assert_eq!(z, 9040);
        assert_eq!(p[z], PoseError::ZERO);
        assert!(p[z].dx_mm.is_sign_positive() && p[z].dtheta_deg.is_sign_positive());
        // Every coordinate an exact integer in range, every combination exactly once.
        let mut seen = std::collections::HashSet::new();
        for q in &p {
            for (v, h) in [(q.dx_mm, 10.0), (q.dy_mm, 10.0), (q.dtheta_deg, 20.0)] {
                assert_eq!(v, v.round());
                assert!(v.abs() <= h);
            }
            assert!(seen.insert((q.dx_mm as i64, q.dy_mm as i64, q.dtheta_deg as i64)));
        }
        // The rotation step's radians are the direct conversion of the integer degrees.
        assert_eq!(
            p[1].perturbation(
                ErrorFrame::new(nalgebra::Vector3::z(), nalgebra::Point3::origin()).unwrap()
            )
            .dtheta_rad,
            (-19.0f64).to_radians()
        );
    }

    #[test]
    fn grid_configurable_axes_use_the_lattice_through_zero() {
        let a = GridAxis {
            min: -0.3,
            max: 0.25,
            step: 0.1,
        };
        assert_eq!(a.len(), 6);
        assert_eq!(a.value(0), -3.0 * 0.1);
        assert_eq!(a.value(3), 0.0);
        let m = ErrorModel {
            x_mm: GridAxis::symmetric(2.0, 2.0),
            y_mm: GridAxis::symmetric(0.0, 1.0),
            theta_deg: GridAxis {
                min: 5.0,
                max: 15.0,
                step: 5.0,
            },
            sampling: Sampling::Grid,
        };
        assert_eq!(m.len(), 9); // 3 x 1 x 3
        assert_eq!(m.zero_index(), None);
        assert!(ErrorModel {
            x_mm: GridAxis {
                min: 1.0,
                max: 0.0,
                step: 1.0
            },
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(ErrorModel {
            x_mm: GridAxis {
                min: 0.1,
                max: 0.2,
                step: 1.0
            },
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(ErrorModel {
            theta_deg: GridAxis {
                min: 0.0,
                max: 1.0,
                step: 0.0
            },
            ..Default::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn grid_random_sampling_is_seeded_and_in_range() {
        let u = ErrorModel::with_sampling(Sampling::Uniform { n: 2000, seed: 7 });
        let p = u.poses();
        assert_eq!(p, u.poses());
        assert_ne!(
            p,
            ErrorModel::with_sampling(Sampling::Uniform { n: 2000, seed: 8 }).poses()
        );
        assert!(p
            .iter()
            .all(|q| q.dx_mm.abs() <= 10.0 && q.dy_mm.abs() <= 10.0 && q.dtheta_deg.abs() <= 20.0));
        let mean = p.iter().map(|q| q.dtheta_deg).sum::<f64>() / 2000.0;
        assert!(mean.abs() < 1.0, "{mean}");
        let g = ErrorModel::gaussian(20_000, 3).poses();
        let var = |f: &dyn Fn(&PoseError) -> f64| {
            g.iter().map(|q| f(q) * f(q)).sum::<f64>() / g.len() as f64
        };
        assert!((var(&|q| q.dx_mm).sqrt() - 5.0).abs() < 0.15);
        assert!((var(&|q| q.dy_mm).sqrt() - 5.0).abs() < 0.15);
        assert!((var(&|q| q.dtheta_deg).sqrt() - 10.0).abs() < 0.3);
    }
}
