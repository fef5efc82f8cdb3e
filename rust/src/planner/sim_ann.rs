//! GraspIt!'s simulated annealing (`SimAnn`, after Ingber's Very Fast Simulated Re-annealing)
//! with its `ANNEAL_DEFAULT` schedule.
//!
//! Step k (starting at `k0`): the neighbour temperature `T_y = t0 exp(-yc k^(1/ydims))`
//! scales every variable's jump, `v' = v + y(T_y) * max_jump` with Ingber's distribution
//! `y = sign(u - 1/2) T ((1 + 1/T)^|2u - 1| - 1)`, redrawn until `v'` is in range (angles
//! wrap). Up to 11 neighbours are drawn until one is legal; none legal = the step fails and
//! `k` does not advance. The legal neighbour replaces the current state with probability
//! `min(1, exp(err_adj (E - E') / T_h))`, `T_h = t0 exp(-hc k^(1/hdims))`.

use super::search::{SearchState, SearchVariable};

/// The annealing schedule (GraspIt!'s `SimAnnParams`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnnealParams {
    pub yc: f64,
    pub hc: f64,
    pub ydims: f64,
    pub hdims: f64,
    pub nbr_adj: f64,
    pub err_adj: f64,
    pub t0: f64,
    /// First step (the schedule's k at the start).
    pub k0: u64,
}

impl AnnealParams {
    /// GraspIt!'s `ANNEAL_DEFAULT` (`simAnnParams.cpp`), the planner dialog's schedule.
    pub const DEFAULT: AnnealParams = AnnealParams {
        yc: 7.0,
        hc: 7.0,
        ydims: 8.0,
        hdims: 8.0,
        nbr_adj: 1.0,
        err_adj: 1.0e-6,
        t0: 1.0e6,
        k0: 30_000,
    };

    /// `t0 exp(-c k^(1/d))`.
    pub fn cooling(&self, c: f64, k: u64, d: f64) -> f64 {
        self.t0 * (-c * (k as f64).powf(1.0 / d)).exp()
    }
}

/// Neighbours drawn per step before the step fails (GraspIt!: attempts 0..=10).
pub const MAX_ATTEMPTS: usize = 11;
/// GraspIt! gives up redrawing an out-of-range variable after this many tries; we then clamp.
const MAX_REDRAWS: usize = 100;
/// Values this close outside the range are snapped onto it (GraspIt!'s TINY, in its units).
const TINY: f64 = 1.0e-7;

/// A small, fast, seedable generator (xoshiro256**, seeded by splitmix64): the planner's
/// only source of randomness, so a seed fixes the search on every machine.
#[derive(Clone, Debug)]
pub struct Rng([u64; 4]);

impl Rng {
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Rng([next(), next(), next(), next()])
    }

    fn next_u64(&mut self) -> u64 {
        let s = &mut self.0;
        let r = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        r
    }

    /// Uniform in [0, 1], both ends included (as `rand() / RAND_MAX`).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / ((1u64 << 53) - 1) as f64
    }
}

/// Ingber's neighbour distribution at temperature `t`: in [-1, 1], concentrated near 0 as
/// `t` falls.
pub fn neighbour_step(t: f64, rng: &mut Rng) -> f64 {
    let u = rng.unit();
    let v = (2.0 * u - 1.0).abs();
    let y = t * ((1.0 + 1.0 / t).powf(v) - 1.0);
    if u < 0.5 {
        -y
    } else {
        y
    }
}

fn neighbour_variable(var: &mut SearchVariable, t: f64, rng: &mut Rng) {
    let mut v = var.max + 1.0;
    let mut tries = 0;
    while v > var.max || v < var.min {
        tries += 1;
        v = var.value + neighbour_step(t, rng) * var.max_jump;
        if var.circular {
            if v > var.max {
                v -= var.range();
            } else if v < var.min {
                v += var.range();
            }
        }
        if v > var.max && v - var.max < TINY {
            v = var.max;
        }
        if v < var.min && v - var.min > -TINY {
            v = var.min;
        }
        if tries == MAX_REDRAWS {
            v = v.clamp(var.min, var.max);
            break;
        }
    }
    var.value = v;
}

/// A neighbour of `s` at neighbour temperature `t`: every variable moved (position first,
/// then posture, as GraspIt! draws them).
pub fn neighbour(s: &SearchState, t: f64, rng: &mut Rng) -> SearchState {
    let mut n = s.clone();
    for var in n.position.iter_mut().chain(n.posture.iter_mut()) {
        neighbour_variable(var, t, rng);
    }
    n
}

/// What one annealing step did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepResult {
    /// No legal neighbour among [`MAX_ATTEMPTS`]; the step counter did not advance.
    Fail,
    /// A legal neighbour was found and rejected.
    Keep,
    /// The current state moved to the neighbour.
    Jump,
}

/// One annealing step at step `*k`: `energy` returns `None` for an illegal state.
pub fn iterate(
    params: &AnnealParams,
    k: &mut u64,
    current: &mut SearchState,
    rng: &mut Rng,
    mut energy: impl FnMut(&SearchState) -> Option<f64>,
) -> StepResult {
    let ty = params.cooling(params.yc, *k, params.ydims);
    let mut found = None;
    for _ in 0..MAX_ATTEMPTS {
        let n = neighbour(current, ty * params.nbr_adj, rng);
        if let Some(e) = energy(&n) {
            found = Some((n, e));
            break;
        }
    }
    let Some((mut n, e)) = found else {
        return StepResult::Fail;
    };
    n.energy = e;
    n.step = *k;
    let th = params.cooling(params.hc, *k, params.hdims);
    let (old, new) = (params.err_adj * current.energy, params.err_adj * e);
    let p = if new < old {
        1.0
    } else {
        ((old - new) / th).exp()
    };
    let u = rng.unit();
    *k += 1;
    if p > u {
        *current = n;
        StepResult::Jump
    } else {
        StepResult::Keep
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planner_schedule_is_graspits() {
        let p = AnnealParams::DEFAULT;
        // T at GraspIt!'s first and last steps of a 70,000-step run.
        let t = |k: u64| p.cooling(7.0, k, 8.0);
        assert!((t(30_000) / (1e6 * (-7.0 * 30_000f64.powf(0.125)).exp()) - 1.0).abs() < 1e-15);
        assert!(t(30_000) > 5e-6 && t(30_000) < 2e-5 && t(70_000) < 1e-6);
        let mut rng = Rng::new(1);
        let ys: Vec<f64> = (0..10_000)
            .map(|_| neighbour_step(t(30_000), &mut rng))
            .collect();
        assert!(ys.iter().all(|y| y.abs() <= 1.0));
        // Heavy concentration near zero, both signs.
        let small = ys.iter().filter(|y| y.abs() < 0.01).count();
        assert!(small > 5_000, "{small}");
        assert!(ys.iter().any(|&y| y > 0.5) && ys.iter().any(|&y| y < -0.5));
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        assert!((0..100).all(|_| a.unit() == b.unit()));
    }

    #[test]
    fn planner_circular_variables_wrap() {
        let mut rng = Rng::new(3);
        let mut v = SearchVariable {
            min: -1.0,
            max: 1.0,
            value: 0.99,
            max_jump: 1.0,
            circular: true,
        };
        for _ in 0..1000 {
            neighbour_variable(&mut v, 0.5, &mut rng);
            assert!((-1.0..=1.0).contains(&v.value));
        }
    }
}
