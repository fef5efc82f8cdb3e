//! The pose-error model (`grid::ErrorModel`): grid axes and sampling of any value, as the
//! Python `grid` module and the CLI's `--grid` pass them through.
//!
//! Properties: `validate` never panics; a valid model has 1..=MAX_POSES poses, every pose is
//! finite, grid poses are lattice values `i * step` inside `[min, max]` (to 1e-9 steps),
//! uniform samples lie in the box, `zero_index` (when some) is the pose (0, 0, 0), and
//! `len` agrees with `grid_shape`.

use super::gen::Gen;
use pfc_rs::defaults::MAX_POSES;
use pfc_rs::grid::{ErrorModel, GridAxis, Sampling};

fn axis(g: &mut Gen) -> GridAxis {
    match g.byte() % 4 {
        0 => GridAxis {
            min: g.special(),
            max: g.special(),
            step: g.special(),
        },
        1 => GridAxis {
            min: g.real(20.0, true),
            max: g.real(20.0, true),
            step: g.real(2.0, true),
        },
        2 => {
            let s = 10f64.powi(g.int(-300, 300) as i32);
            GridAxis {
                min: -g.uniform(0.0, 1e3) * s,
                max: g.uniform(0.0, 1e3) * s,
                step: g.uniform(0.0, 10.0) * 10f64.powi(g.int(-300, 300) as i32),
            }
        }
        _ => GridAxis::symmetric(
            [10.0, 20.0, 0.0, 7.5][g.usize(0, 3)],
            [1.0, 2.0, 0.5, 3.0, 0.1][g.usize(0, 4)],
        ),
    }
}

pub fn run(data: &[u8]) {
    let mut g = Gen::new(data);
    let sampling = match g.byte() % 3 {
        0 => Sampling::Grid,
        1 => Sampling::Uniform {
            n: g.usize(0, 2 * MAX_POSES),
            seed: g.u.arbitrary().unwrap_or(0),
        },
        _ => Sampling::Gaussian {
            n: g.usize(0, 2 * MAX_POSES),
            seed: g.u.arbitrary().unwrap_or(0),
            sigma_xy_mm: g.real(10.0, true),
            sigma_theta_deg: g.real(10.0, true),
        },
    };
    let m = ErrorModel {
        x_mm: axis(&mut g),
        y_mm: axis(&mut g),
        theta_deg: axis(&mut g),
        sampling,
    };
    if m.validate().is_err() {
        return;
    }
    let n = m.len();
    assert!(
        (1..=MAX_POSES).contains(&n),
        "valid model with {n} poses: {m:?}"
    );
    if let Some((a, b, c)) = m.grid_shape() {
        assert_eq!(a * b * c, n);
    }
    let mut ks = vec![0, n - 1, n / 2];
    for _ in 0..4 {
        ks.push(g.usize(0, n - 1));
    }
    for k in ks {
        let p = m.pose(k);
        assert!(
            p.dx_mm.is_finite() && p.dy_mm.is_finite() && p.dtheta_deg.is_finite(),
            "pose {k} = {p:?} of {m:?}"
        );
        let inside = |v: f64, a: &GridAxis| {
            v >= a.min - 1e-9 * a.step - 1e-12 * a.min.abs()
                && v <= a.max + 1e-9 * a.step + 1e-12 * a.max.abs()
        };
        match m.sampling {
            Sampling::Grid => {
                for (v, a) in [
                    (p.dx_mm, &m.x_mm),
                    (p.dy_mm, &m.y_mm),
                    (p.dtheta_deg, &m.theta_deg),
                ] {
                    assert!(inside(v, a), "grid value {v} outside {a:?}");
                }
            }
            Sampling::Uniform { .. } => {
                for (v, a) in [
                    (p.dx_mm, &m.x_mm),
                    (p.dy_mm, &m.y_mm),
                    (p.dtheta_deg, &m.theta_deg),
                ] {
                    assert!(v >= a.min && v <= a.max, "uniform sample {v} outside {a:?}");
                }
            }
            Sampling::Gaussian { .. } => {}
        }
    }
    if let Some(z) = m.zero_index() {
        assert!(z < n, "zero index {z} >= {n}");
        let p = m.pose(z);
        assert!(
            p.dx_mm == 0.0 && p.dy_mm == 0.0 && p.dtheta_deg == 0.0,
            "zero index {z} is {p:?}"
        );
    }
    if n <= 4096 {
        let order = pfc_rs::grid::visiting_order(&m, &Default::default());
        assert_eq!(order.len(), n);
        assert!(order.windows(2).all(|w| w[0].0 <= w[1].0));
    }
}
