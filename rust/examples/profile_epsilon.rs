//! Profiling driver: `cargo run --release --example profile_epsilon -- CONTACTS COUNT`.
use pfc_rs::quality::{self, synthetic};
fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let (k, count) = (
        a.first().copied().unwrap_or(6),
        a.get(1).copied().unwrap_or(2000),
    );
    let sets = synthetic::wrench_sets(count, k, 2.0, 8, 7);
    let t = std::time::Instant::now();
    let mut fc = 0;
    let mut it = 0;
    let mut times = Vec::new();
    for w in &sets {
        let t1 = std::time::Instant::now();
        let q = quality::grasp_quality(w, &Default::default()).unwrap();
        times.push(t1.elapsed().as_secs_f64());
        fc += q.force_closure as usize;
        it += q.iterations;
    }
    times.sort_by(f64::total_cmp);
    println!("median {:.1} us", times[times.len() / 2] * 1e6);
    let dt = t.elapsed().as_secs_f64() / count as f64;
    println!(
        "{k} contacts: {:.1} us per epsilon, {fc}/{count} fc, {:.1} iterations",
        dt * 1e6,
        it as f64 / count as f64
    );
    let t = std::time::Instant::now();
    let mut n = 0;
    for w in &sets {
        n += quality::force_closure(w, 0.001).unwrap() as usize;
    }
    println!(
        "fc test: {:.1} us ({n} true)",
        t.elapsed().as_secs_f64() / count as f64 * 1e6
    );
}
