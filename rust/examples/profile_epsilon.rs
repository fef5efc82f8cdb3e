//! Profiling driver for the epsilon engine, two ways:
//!
//! - `cargo run --release --example profile_epsilon -- CONTACTS COUNT`: synthetic ellipsoid
//!   grasps;
//! - `cargo run --release --example profile_epsilon -- FILE [FAMILY [WRENCHES [REPEAT]]]`:
//!   the sets `benches/bench_epsilon.py --export FILE` wrote (simulation-drawn families),
//!   optionally only one family and wrench count ("all" for every one).
//!
//! Prints per family and size the median epsilon and fc times (us), and the median
//! iterations, vertices and live facets of the inner polytope.
use pfc_rs::quality::{self, synthetic, Wrench};
use std::collections::BTreeMap;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn report(name: &str, sets: &[Vec<Wrench>], repeat: usize) {
    let (mut te, mut tf) = (Vec::new(), Vec::new());
    let (mut it, mut nv, mut nf) = (Vec::new(), Vec::new(), Vec::new());
    let mut fc = 0;
    // Order-sensitive digest of every epsilon's bits: equal digests = bit-identical results.
    let mut digest = 0u64;
    for w in sets {
        let mut best = (f64::INFINITY, f64::INFINITY);
        let mut q = None;
        for _ in 0..repeat {
            let t = std::time::Instant::now();
            q = Some(quality::grasp_quality(w, &Default::default()).unwrap());
            best.0 = best.0.min(t.elapsed().as_secs_f64());
            let t = std::time::Instant::now();
            fc += quality::force_closure(w, 0.001).unwrap() as usize;
            best.1 = best.1.min(t.elapsed().as_secs_f64());
        }
        let q = q.unwrap();
        digest = digest.rotate_left(7) ^ q.epsilon.to_bits() ^ (q.iterations as u64) << 48;
        te.push(best.0 * 1e6);
        tf.push(best.1 * 1e6);
        it.push(q.iterations as f64);
        nv.push(q.vertices as f64);
        nf.push(q.facets as f64);
    }
    let (e, f) = (median(te), median(tf));
    println!(
        "{name:>12} {:>4} sets: epsilon {e:7.1} us, fc {f:6.1} us ({:.1}x), iterations {:.0}, vertices {:.0}, facets {:.0}, fc true {}, digest {digest:016x}",
        sets.len(),
        e / f,
        median(it),
        median(nv),
        median(nf),
        fc / repeat
    );
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if let Some(path) = a.first().filter(|s| s.parse::<usize>().is_err()) {
        let family = a.get(1).map(String::as_str).unwrap_or("all");
        let size: Option<usize> = a.get(2).and_then(|s| s.parse().ok());
        let repeat: usize = a.get(3).map(|s| s.parse().unwrap()).unwrap_or(3);
        let text = std::fs::read_to_string(path).expect("readable set file");
        let mut groups: BTreeMap<(String, usize), Vec<Vec<Wrench>>> = BTreeMap::new();
        for line in text.lines() {
            let mut it = line.split_whitespace();
            let (Some(fam), Some(m)) = (it.next(), it.next()) else {
                continue;
            };
            let m: usize = m.parse().unwrap();
            if (family != "all" && fam != family) || size.is_some_and(|s| s != m) {
                continue;
            }
            let x: Vec<f64> = it.map(|s| s.parse().unwrap()).collect();
            assert_eq!(
                x.len(),
                6 * m,
                "{fam}: {} numbers for {m} wrenches",
                x.len()
            );
            let w = x.chunks(6).map(|c| std::array::from_fn(|k| c[k])).collect();
            groups.entry((fam.to_string(), m)).or_default().push(w);
        }
        for ((fam, m), sets) in &groups {
            report(&format!("{fam} {m}"), sets, repeat);
        }
        return;
    }
    let n: Vec<usize> = a.iter().map(|s| s.parse().unwrap()).collect();
    let (k, count) = (
        n.first().copied().unwrap_or(6),
        n.get(1).copied().unwrap_or(2000),
    );
    report(
        &format!("ellipsoid {}", k * 8),
        &synthetic::wrench_sets(count, k, 2.0, 8, 7),
        1,
    );
}
