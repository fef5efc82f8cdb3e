//! The one place every default of the paper's setup is defined (Weisz & Allen 2012).
//! Python reads these through the binding layer; nothing else restates them.

/// Coulomb friction coefficient: GraspIt!'s rubber-on-rubber, used for every link (Sec. III).
pub const MU: f64 = 2.0;
/// Friction-cone edges per point contact (GraspIt!'s linearisation).
pub const CONE_EDGES: usize = 8;
/// Force-closure margin: P(fc) = P(epsilon > DELTA) (Sec. III).
pub const FC_DELTA: f64 = 0.001;
/// Contact threshold of GraspIt! 2012: link-object gaps below this are contacts (metres).
pub const CONTACT_THRESHOLD_M: f64 = 1.0e-4;
/// GraspIt!'s `Contact::THRESHOLD` in today's source (qt5 branch): for like-for-like runs.
pub const GRASPIT_CONTACT_THRESHOLD_M: f64 = 2.0e-4;
/// Pose-error grid of the paper: x, y in [-10, 10] mm, theta in [-20, 20] deg, 1 mm / 1 deg steps.
pub const GRID_XY_HALF_RANGE_MM: f64 = 10.0;
pub const GRID_XY_STEP_MM: f64 = 1.0;
pub const GRID_THETA_HALF_RANGE_DEG: f64 = 20.0;
pub const GRID_THETA_STEP_DEG: f64 = 1.0;
/// Random sampling of the error model (our addition, Dex-Net style): Gaussian standard
/// deviations, half the paper's half-ranges, so the grid's box is +-2 sigma on every axis.
pub const GAUSSIAN_SIGMA_XY_MM: f64 = 5.0;
pub const GAUSSIAN_SIGMA_THETA_DEG: f64 = 10.0;
/// Robustness radius: poses visited in batches of this many (parallel within a batch).
pub const ROBUSTNESS_BATCH: usize = 64;

/// Input limits (not defaults): beyond them a request is refused rather than run out of
/// memory or lose precision.
/// Friction-cone edges per contact (GraspIt! uses 8; 1024 is already a near-exact cone).
pub const MAX_CONE_EDGES: usize = 1024;
/// Poses of one error model, grid or sampled (the paper's grid has 18,081).
pub const MAX_POSES: usize = 100_000_000;
/// Wrench magnitudes: squared norms of larger (or smaller nonzero) wrenches overflow
/// (underflow) f64, so such sets are refused; rescale them (epsilon scales linearly).
pub const MAX_WRENCH_NORM: f64 = 1e100;
pub const MIN_WRENCH_NORM: f64 = 1e-100;
/// A pose matrix's 3x3 block must be orthonormal to this (max |R^T R - I|), det > 0.
pub const ROTATION_TOLERANCE: f64 = 1e-6;
