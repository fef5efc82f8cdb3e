//! Epsilon and force closure on Barrett-like grasps (3-12 contacts, 8 cone edges, mu = 2),
//! side by side: the expanding polytope, its early-stopping fc test, qhull's full hull (what
//! GraspIt! does), and Clarabel's exact-cone programs.
//!
//! `cargo bench --bench epsilon`

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use pfc_rs::defaults::{FC_DELTA, MU};
use pfc_rs::quality::{self, conic, synthetic, DiscSet, QualityOptions};

fn qhull_epsilon(w: &[[f64; 6]]) -> f64 {
    let qh = qhull::Qh::builder()
        .compute(true)
        .triangulate(true)
        .build_from_iter(w.iter().copied());
    match qh {
        Ok(qh) => qh
            .facets()
            .map(|f| -f.offset())
            .fold(f64::INFINITY, f64::min),
        Err(_) => -1.0,
    }
}

fn bench(c: &mut Criterion) {
    let opts = QualityOptions::default();
    let mut g = c.benchmark_group("epsilon");
    g.sample_size(10);
    g.warm_up_time(std::time::Duration::from_millis(500));
    g.measurement_time(std::time::Duration::from_secs(3));
    for contacts in [3usize, 6, 8, 12] {
        let wrenches = contacts * 8;
        // Force-closure sets only: the case every path must solve to the end.
        let sets: Vec<_> = synthetic::wrench_sets(400, contacts, MU, 8, 42)
            .into_iter()
            .filter(|w| quality::grasp_quality(w, &opts).unwrap().force_closure)
            .take(40)
            .collect();
        g.bench_with_input(
            BenchmarkId::new("expanding_polytope", wrenches),
            &sets,
            |b, sets| {
                b.iter(|| {
                    sets.iter()
                        .map(|w| quality::grasp_quality(black_box(w), &opts).unwrap().epsilon)
                        .sum::<f64>()
                })
            },
        );
        g.bench_with_input(
            BenchmarkId::new("fc_delta_0.001", wrenches),
            &sets,
            |b, sets| {
                b.iter(|| {
                    sets.iter()
                        .filter(|w| quality::force_closure(black_box(w), FC_DELTA).unwrap())
                        .count()
                })
            },
        );
        g.bench_with_input(
            BenchmarkId::new("qhull_full_hull", wrenches),
            &sets,
            |b, sets| {
                b.iter(|| {
                    sets.iter()
                        .map(|w| qhull_epsilon(black_box(w)))
                        .sum::<f64>()
                })
            },
        );
        if contacts <= 8 {
            let grasps: Vec<_> = (0..40u64)
                .map(|k| synthetic::ellipsoid_contacts(contacts, [0.05, 0.04, 0.03], 1000 + k))
                .collect();
            g.bench_with_input(
                BenchmarkId::new("exact_cone_expanding_polytope", wrenches),
                &grasps,
                |b, grasps| {
                    b.iter(|| {
                        grasps
                            .iter()
                            .map(|(cs, s)| {
                                quality::epsilon::quality_of(
                                    &DiscSet::new(cs, MU, s, 8),
                                    &[],
                                    &opts,
                                )
                                .epsilon
                            })
                            .sum::<f64>()
                    })
                },
            );
            g.bench_with_input(
                BenchmarkId::new("exact_cone_clarabel_fc", wrenches),
                &grasps,
                |b, grasps| {
                    b.iter(|| {
                        grasps
                            .iter()
                            .filter(|(cs, s)| {
                                conic::exact_cone_force_closure(cs, MU, s)
                                    .unwrap()
                                    .force_closure
                            })
                            .count()
                    })
                },
            );
            g.bench_with_input(
                BenchmarkId::new("clarabel_min_norm_socp", wrenches),
                &sets,
                |b, sets| {
                    b.iter(|| {
                        sets.iter()
                            .map(|w| conic::min_norm_distance(black_box(w)).unwrap().distance)
                            .sum::<f64>()
                    })
                },
            );
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
