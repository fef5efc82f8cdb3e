//! Structured values from fuzz bytes: numbers that are mostly "nice" (small lattice values,
//! so duplicates, coplanarity and exact symmetry are common), sometimes anywhere in f64, and
//! now and then special (0, subnormal, huge, NaN, inf). Every method is total: once the
//! bytes run out, `arbitrary` yields zeros and the generator keeps going.

use arbitrary::Unstructured;

pub struct Gen<'a> {
    pub u: Unstructured<'a>,
}

impl<'a> Gen<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Gen {
            u: Unstructured::new(data),
        }
    }

    pub fn byte(&mut self) -> u8 {
        self.u.arbitrary().unwrap_or(0)
    }

    pub fn bool(&mut self) -> bool {
        self.byte() & 1 == 1
    }

    /// An integer in `lo..=hi`.
    pub fn int(&mut self, lo: i64, hi: i64) -> i64 {
        self.u.int_in_range(lo..=hi).unwrap_or(lo)
    }

    pub fn usize(&mut self, lo: usize, hi: usize) -> usize {
        self.u.int_in_range(lo..=hi).unwrap_or(lo)
    }

    /// Any f64 bit pattern (NaN and infinities included).
    pub fn any_f64(&mut self) -> f64 {
        f64::from_bits(self.u.arbitrary().unwrap_or(0))
    }

    /// Uniform in `[lo, hi]` (finite bounds).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let x: u32 = self.u.arbitrary().unwrap_or(0);
        lo + (hi - lo) * (x as f64 / u32::MAX as f64)
    }

    /// A value of magnitude about `scale`: a lattice value `k/4 * scale` (k in -8..8) most of
    /// the time, else uniform in `[-scale, scale]`, else a special value (only when
    /// `specials`).
    pub fn real(&mut self, scale: f64, specials: bool) -> f64 {
        match self.byte() % 16 {
            0..=8 => self.int(-8, 8) as f64 * 0.25 * scale,
            9..=13 => self.uniform(-scale, scale),
            14 if specials => self.special(),
            _ => self.uniform(-scale, scale) * 10f64.powi(self.int(-12, 12) as i32),
        }
    }

    /// 0, -0, tiny, subnormal, huge, NaN, infinities, or any bit pattern.
    pub fn special(&mut self) -> f64 {
        match self.byte() % 10 {
            0 => 0.0,
            1 => -0.0,
            2 => 1e-300,
            3 => 5e-324,
            4 => 1e300,
            5 => -1e300,
            6 => f64::NAN,
            7 => f64::INFINITY,
            8 => f64::NEG_INFINITY,
            _ => self.any_f64(),
        }
    }

    /// A power of two `2^e`, e in `lo..=hi`: rescales a set exactly.
    pub fn pow2(&mut self, lo: i32, hi: i32) -> f64 {
        2f64.powi(self.int(lo as i64, hi as i64) as i32)
    }

    pub fn vec3(&mut self, scale: f64, specials: bool) -> [f64; 3] {
        [
            self.real(scale, specials),
            self.real(scale, specials),
            self.real(scale, specials),
        ]
    }

    /// A unit vector: a lattice direction (axes, diagonals) or a uniform-ish one.
    pub fn unit3(&mut self) -> [f64; 3] {
        loop {
            let v = if self.bool() {
                [
                    self.int(-1, 1) as f64,
                    self.int(-1, 1) as f64,
                    self.int(-1, 1) as f64,
                ]
            } else {
                [
                    self.uniform(-1.0, 1.0),
                    self.uniform(-1.0, 1.0),
                    self.uniform(-1.0, 1.0),
                ]
            };
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if n > 1e-3 {
                return [v[0] / n, v[1] / n, v[2] / n];
            }
            if self.u.is_empty() {
                return [0.0, 0.0, 1.0];
            }
        }
    }

    /// A unit quaternion `[w, x, y, z]` (lattice or uniform-ish).
    pub fn unit_quaternion(&mut self) -> [f64; 4] {
        let v = if self.bool() {
            [
                self.int(-1, 1) as f64,
                self.int(-1, 1) as f64,
                self.int(-1, 1) as f64,
                self.int(-1, 1) as f64,
            ]
        } else {
            [
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
                self.uniform(-1.0, 1.0),
            ]
        };
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n < 1e-3 {
            return [1.0, 0.0, 0.0, 0.0];
        }
        v.map(|x| x / n)
    }
}

/// Largest Euclidean norm of the rows, computed without overflow or underflow (the reference
/// the targets check the core's magnitude limits against).
pub fn robust_max_norm<const N: usize>(rows: &[[f64; N]]) -> f64 {
    rows.iter()
        .map(|r| {
            let m = r.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            if m == 0.0 || !m.is_finite() {
                return m;
            }
            m * r.iter().map(|v| (v / m) * (v / m)).sum::<f64>().sqrt()
        })
        .fold(0.0, f64::max)
}

/// A triangle mesh: vertices (metres) and triangles.
pub type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// Closed, outward-wound axis-aligned box with half extents `h` (12 triangles).
pub fn box_mesh(h: [f64; 3]) -> Mesh {
    let v: Vec<[f64; 3]> = (0..8u32)
        .map(|i| {
            let s = |bit: u32| if i & bit != 0 { 1.0 } else { -1.0 };
            [s(1) * h[0], s(2) * h[1], s(4) * h[2]]
        })
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let t = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    (v, t)
}

/// Closed octahedron of radius `r` (6 vertices, 8 triangles), outward wound.
pub fn octahedron(r: f64) -> Mesh {
    let v = vec![
        [r, 0.0, 0.0],
        [-r, 0.0, 0.0],
        [0.0, r, 0.0],
        [0.0, -r, 0.0],
        [0.0, 0.0, r],
        [0.0, 0.0, -r],
    ];
    let t = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    (v, t)
}

/// A UV sphere of radius `r` (closed, outward wound): `nu` segments around, `nv` rings.
pub fn sphere(r: f64, nu: u32, nv: u32) -> Mesh {
    let (nu, nv) = (nu.max(3), nv.max(2));
    let mut v = vec![[0.0, 0.0, r], [0.0, 0.0, -r]];
    for i in 1..nv {
        let phi = std::f64::consts::PI * i as f64 / nv as f64;
        for j in 0..nu {
            let th = std::f64::consts::TAU * j as f64 / nu as f64;
            v.push([
                r * phi.sin() * th.cos(),
                r * phi.sin() * th.sin(),
                r * phi.cos(),
            ]);
        }
    }
    let ring = |i: u32, j: u32| 2 + (i - 1) * nu + j % nu;
    let mut t = Vec::new();
    for j in 0..nu {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        t.push([1, ring(nv - 1, j + 1), ring(nv - 1, j)]);
    }
    for i in 1..nv - 1 {
        for j in 0..nu {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            t.push([a, c, b]);
            t.push([b, c, d]);
        }
    }
    (v, t)
}

impl Gen<'_> {
    /// A mesh of size about `size` metres: a closed shape (box, octahedron, sphere, thin
    /// plate, needle), maybe broken (triangles dropped, flipped, duplicated, degenerate ones
    /// added, vertices jittered or snapped together), or a random triangle soup.
    pub fn mesh(&mut self, size: f64, specials: bool) -> Mesh {
        let (mut v, mut t) = match self.byte() % 6 {
            0 => box_mesh([
                self.uniform(0.1, 1.0) * size,
                self.uniform(0.1, 1.0) * size,
                self.uniform(0.1, 1.0) * size,
            ]),
            1 => octahedron(size),
            2 => sphere(size, self.usize(3, 12) as u32, self.usize(2, 8) as u32),
            // Thin plate and needle: one extent 1e-3 .. 1e-9 of the others.
            3 => box_mesh([size, size, size * 10f64.powi(-(self.int(3, 9) as i32))]),
            4 => box_mesh([
                size * 10f64.powi(-(self.int(3, 9) as i32)),
                size * 1e-4,
                size,
            ]),
            _ => {
                let n = self.usize(1, 24);
                let v: Vec<[f64; 3]> = (0..n).map(|_| self.vec3(size, specials)).collect();
                let m = self.usize(1, 32);
                let t = (0..m)
                    .map(|_| {
                        [
                            self.usize(0, n) as u32,
                            self.usize(0, n - 1) as u32,
                            self.usize(0, n - 1) as u32,
                        ]
                    })
                    .collect();
                (v, t)
            }
        };
        for _ in 0..self.usize(0, 3) {
            match self.byte() % 8 {
                0 if !t.is_empty() => {
                    let i = self.usize(0, t.len() - 1);
                    t.remove(i);
                }
                1 if !t.is_empty() => {
                    let i = self.usize(0, t.len() - 1);
                    t[i].swap(0, 1);
                }
                2 if !t.is_empty() => {
                    let i = self.usize(0, t.len() - 1);
                    t.push(t[i]);
                }
                3 if !v.is_empty() => {
                    let (a, b) = (
                        self.usize(0, v.len() - 1) as u32,
                        self.usize(0, v.len() - 1) as u32,
                    );
                    t.push([a, b, a]);
                }
                4 if !v.is_empty() => {
                    let i = self.usize(0, v.len() - 1);
                    let j = self.usize(0, v.len() - 1);
                    v[i] = v[j];
                }
                5 if !v.is_empty() => {
                    let i = self.usize(0, v.len() - 1);
                    let e = size * 10f64.powi(-(self.int(1, 15) as i32));
                    v[i] = [
                        v[i][0] + self.real(e, false),
                        v[i][1] + self.real(e, false),
                        v[i][2] + self.real(e, false),
                    ];
                }
                6 if specials && !v.is_empty() => {
                    let i = self.usize(0, v.len() - 1);
                    let k = self.usize(0, 2);
                    v[i][k] = self.special();
                }
                _ => {
                    let off = self.vec3(size, false);
                    v.iter_mut()
                        .for_each(|p| (0..3).for_each(|k| p[k] += off[k]));
                }
            }
        }
        (v, t)
    }
}
