//! `pfc_rs`: how robust is a preplanned grasp to object pose error?
//!
//! The modules follow Weisz & Allen (ICRA 2012):
//! - [`quality`]: contact wrenches and the epsilon (Ferrari-Canny) quality, exact (Sec. I-A);
//! - [`object`]: the object mesh with its BVH and GraspIt!'s object frame data;
//! - [`hand`]: the declarative hand model, forward kinematics, the built-in Barrett BH8-280;
//! - [`pipeline`]: the grasping pipeline of Sec. II-A and its continuous collision queries.
//! - [`planner`]: the Eigengrasp planner that makes CGDB-style grasp databases (Sec. II-A's input);
//! - [`grid`]: the pose-error grid of Sec. II-B, P(fc) (Sec. III) and the robustness radius (Sec. V).
//!
//! Units: metres and radians in the core; the paper's mm and degrees appear only in names
//! that say so (`*_mm`, `*_deg`).

pub mod defaults;
pub mod grid;
pub mod hand;
pub mod object;
pub mod pipeline;
pub mod planner;
pub mod quality;
pub mod shapes;

/// Fixed-seed random numbers for the tests.
#[cfg(test)]
pub(crate) mod testing {
    /// The next uniform number in [0, 1) of a 64-bit LCG with state `s`.
    pub(crate) fn lcg(s: &mut u64) -> f64 {
        *s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*s >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform numbers in [0, 1) from a fixed seed ([`lcg`]): the same draws on every run.
    pub(crate) fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || lcg(&mut seed)
    }
}
