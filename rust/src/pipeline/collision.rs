//! Continuous collision between one convex hand link and the object mesh: how far a link may
//! translate (approach, Sec. II-A phases 1b/2b) or rotate about a joint (pre-shape and close,
//! phases 2a/3) before its gap to the object falls to a target, and the contacts it then makes.
//!
//! Frames: poses are of the object and the link in one common frame (world or palm); contact
//! results are in the object frame, as the wrench code wants them. Units: metres, radians.
//!
//! Link shapes: parry `Cuboid`, `Capsule`, `ConvexPolyhedron` or `Ball` in a [`SharedShape`].
//! Every failure is an `Err`; parry panics on degenerate geometry are caught and reported.
//!
//! Distances from parry between a convex shape and a `TriMesh` are to the mesh *surface*, so a
//! link entirely inside a closed object has a positive distance. When the object is watertight
//! this case is detected (one inside/outside test) and reported as penetration.

use std::panic::{catch_unwind, AssertUnwindSafe};

use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::math::{Isometry, Point, Real, Vector, DEFAULT_EPSILON};
use parry3d_f64::na::{Unit, UnitQuaternion};
use parry3d_f64::query::{self, gjk, PointQueryWithLocation, ShapeCastOptions, ShapeCastStatus};
use parry3d_f64::shape::{Shape, SharedShape, TrianglePointLocation, TypedShape};

use crate::defaults::CONTACT_THRESHOLD_M;
use crate::object::GraspObject;
use crate::quality::Contact;

/// GraspIt! drops a contact within this distance (metres) of a closer one on the same link.
pub const CONTACT_MERGE_DISTANCE_M: f64 = 3.0e-3;

/// Gaps (metres) above this define a reliable link-to-object direction (query round-off is
/// ~1e-12 m at hand scale).
const SEPARATED_GAP_M: f64 = 1e-8;

/// Tolerances of the casts and the contact search.
///
/// A cast stops where the gap is in `[target_gap_m, target_gap_m + gap_tolerance_m]`. The
/// defaults (target and tolerance both a quarter of the contact threshold: gaps in
/// `[T/4, T/2]`) land inside GraspIt!'s bisection window `(0, T/2]`, so the stopped link is in
/// contact but clear of numerical overlap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionOptions {
    /// Contact threshold (metres): gaps below it are contacts (the value to pass to [`contacts`]).
    pub threshold_m: f64,
    /// Gap (metres, >= 0) a cast stops at.
    pub target_gap_m: f64,
    /// Accepted excess over the target gap (metres, > 0).
    pub gap_tolerance_m: f64,
    /// Distance queries a cast may spend refining before it returns a safe, unconverged hit.
    pub max_iterations: usize,
}

impl Default for CollisionOptions {
    fn default() -> Self {
        Self {
            threshold_m: CONTACT_THRESHOLD_M,
            target_gap_m: 0.25 * CONTACT_THRESHOLD_M,
            gap_tolerance_m: 0.25 * CONTACT_THRESHOLD_M,
            max_iterations: 1000,
        }
    }
}

impl CollisionOptions {
    fn validate(&self) -> Result<(), CollisionError> {
        let ok = |v: f64| v.is_finite() && v >= 0.0;
        if !(ok(self.threshold_m)
            && ok(self.target_gap_m)
            && ok(self.gap_tolerance_m)
            && self.gap_tolerance_m > 0.0)
        {
            return Err(CollisionError::InvalidInput(format!(
                "options need finite threshold_m >= 0, target_gap_m >= 0 and gap_tolerance_m > 0, got {self:?}"
            )));
        }
        if self.max_iterations == 0 {
            return Err(CollisionError::InvalidInput(
                "options.max_iterations must be >= 1".into(),
            ));
        }
        Ok(())
    }
}

/// Errors of the collision queries: the caller's input, or geometry parry could not handle.
#[derive(Clone, Debug, PartialEq)]
pub enum CollisionError {
    /// The link shape is not one of the supported convex shapes, or has invalid dimensions.
    UnsupportedShape(String),
    /// A pose, direction, axis, distance or option is invalid.
    InvalidInput(String),
    /// parry failed (or panicked) on this configuration.
    Geometry(String),
    /// A motion was still short of its end and of any contact when its cast budget
    /// (`MAX_CAST_RESUMES` casts of `max_iterations` distance queries) ran out.
    Unresolved(String),
}

impl std::fmt::Display for CollisionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CollisionError::UnsupportedShape(m) => write!(f, "unsupported link shape: {m}"),
            CollisionError::InvalidInput(m) => write!(f, "invalid input: {m}"),
            CollisionError::Geometry(m) => write!(f, "geometry query failed: {m}"),
            CollisionError::Unresolved(m) => {
                write!(f, "motion not resolved within the cast budget: {m}")
            }
        }
    }
}

impl std::error::Error for CollisionError {}

/// Where a cast started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartState {
    /// Gap above `target + tolerance`: the link moved.
    Clear,
    /// Already within `target + tolerance` of the object, not overlapping: no motion.
    InContact,
    /// Overlapping the object's surface, or (watertight objects) entirely inside it: no motion.
    Penetrating,
}

/// Result of a cast that stopped before its maximum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CastHit {
    /// Motion allowed: metres (translation) or radians (rotation, same sign as the requested
    /// maximum). Every configuration between the start and here keeps the gap >= the target.
    pub travel: f64,
    /// Gap (metres) at `travel`; 0 when the start is `Penetrating`.
    pub gap_m: f64,
    pub start: StartState,
    /// Gap within `[target, target + tolerance]`. False when the iteration budget ran out:
    /// `travel` is then still safe but short of contact (call again from there).
    pub converged: bool,
    /// Distance queries spent.
    pub iterations: usize,
}

/// One contact between a link and the object (GraspIt! convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// Contact point on the object surface, object frame (metres).
    pub point_on_object: Point<Real>,
    /// Unit normal pointing into the object (from the finger toward the object), object frame.
    pub normal_into_object: Unit<Vector<Real>>,
    /// The matching point on the link surface, in the link's own frame (metres).
    pub point_on_link: Point<Real>,
    /// Link-object gap (metres); negative for a penetrating point.
    pub gap_m: f64,
}

impl ContactPoint {
    /// The quality engine's contact (object frame point and inward normal).
    pub fn to_quality_contact(&self) -> Contact {
        let (p, n) = (self.point_on_object, self.normal_into_object);
        Contact {
            point: [p.x, p.y, p.z],
            normal: [n.x, n.y, n.z],
        }
    }
}

/// Distance (metres) the link can translate along `dir` (common frame; normalised here) before
/// its gap to the object falls to `opts.target_gap_m`.
///
/// `Ok(None)`: the whole `max_dist_m` is free. `Ok(Some(hit))` with `travel = 0` and
/// `start != Clear` when the link starts in contact or penetrating. Uses parry's linear shape
/// cast with a target distance, checked and refined by conservative advancement (a translation
/// by `s` moves every point by `s`, so stepping by `gap - target` never tunnels).
pub fn cast_translation(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    shape_pose: &Isometry<Real>,
    dir: &Vector<Real>,
    max_dist_m: f64,
    opts: &CollisionOptions,
) -> Result<Option<CastHit>, CollisionError> {
    guarded("cast_translation", || {
        opts.validate()?;
        check_pose("obj_pose", obj_pose)?;
        check_pose("shape_pose", shape_pose)?;
        let d = unit("dir", dir)?;
        if !(max_dist_m.is_finite() && max_dist_m >= 0.0) {
            return Err(CollisionError::InvalidInput(format!(
                "max_dist_m must be finite and >= 0, got {max_dist_m}"
            )));
        }
        let link = LinkFeatures::of(shape.as_ref(), false)?;
        let pose0 = obj_pose.inv_mul(shape_pose);
        let d = obj_pose.inverse_transform_unit_vector(&d);
        let shape = shape.as_ref();

        let (g0, start) = classify_start(obj, &pose0, shape, &link, opts)?;
        if start != StartState::Clear {
            return Ok(Some(stopped_at_start(g0, start, opts)));
        }

        let pose_at = |s: f64| {
            Isometry::from_parts(
                (pose0.translation.vector + d.into_inner() * s).into(),
                pose0.rotation,
            )
        };
        let cast_opts = ShapeCastOptions {
            max_time_of_impact: max_dist_m,
            target_distance: opts.target_gap_m,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: false,
        };
        let first = query::cast_shapes(
            &Isometry::identity(),
            &Vector::zeros(),
            obj.mesh(),
            &pose0,
            &d,
            shape,
            cast_opts,
        );
        let s_parry = match first {
            Ok(None) => return Ok(None),
            Ok(Some(hit)) if hit.status == ShapeCastStatus::Converged => {
                hit.time_of_impact.clamp(0.0, max_dist_m)
            }
            // Unsupported pair or a cast that did not converge: pure conservative advancement.
            _ => 0.0,
        };

        // Check parry's answer; resume from 0 if it overshot the target (never trust an unsafe start).
        let g = gap(obj, &pose_at(s_parry), shape)?;
        let (s, g) = if g < opts.target_gap_m - overshoot_slack(opts) {
            (0.0, g0)
        } else {
            (s_parry, g)
        };
        advance(obj, shape, &pose_at, s, g, max_dist_m, 2, opts, Some)
    })
}

/// Angle (radians) the link can rotate about the axis through `axis_point` along `axis_dir`
/// (common frame, right-hand rule; the axis is normalised here), from 0 toward `max_angle_rad`,
/// before its gap to the object falls to `opts.target_gap_m`. A negative `max_angle_rad`
/// rotates the other way; `travel` then has the same sign.
///
/// Conservative advancement: no point of the link is farther than R (its lever arm, the largest
/// distance of the shape from the axis) from the axis, so a rotation by `a` moves any point by at
/// most `2 R sin(a / 2)`; stepping so that this equals `gap - target` can never pass through
/// anything, however thin. `Ok(None)`: the whole range is free.
#[allow(clippy::too_many_arguments)]
pub fn cast_rotation(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    shape_pose: &Isometry<Real>,
    axis_point: &Point<Real>,
    axis_dir: &Vector<Real>,
    max_angle_rad: f64,
    opts: &CollisionOptions,
) -> Result<Option<CastHit>, CollisionError> {
    guarded("cast_rotation", || {
        opts.validate()?;
        check_pose("obj_pose", obj_pose)?;
        check_pose("shape_pose", shape_pose)?;
        let a = unit("axis_dir", axis_dir)?;
        if !max_angle_rad.is_finite() || axis_point.coords.iter().any(|c| !c.is_finite()) {
            return Err(CollisionError::InvalidInput(format!(
                "max_angle_rad and axis_point must be finite, got {max_angle_rad} and {axis_point:?}"
            )));
        }
        let link = LinkFeatures::of(shape.as_ref(), false)?;
        let sign = if max_angle_rad < 0.0 { -1.0 } else { 1.0 };
        let max_abs = max_angle_rad.abs();
        let pose0 = obj_pose.inv_mul(shape_pose);
        let p = obj_pose.inverse_transform_point(axis_point);
        let a = Unit::new_unchecked(obj_pose.inverse_transform_unit_vector(&a).into_inner() * sign);
        let shape = shape.as_ref();

        let lever = link.lever_arm(&pose0, &p, &a);
        let (g0, start) = classify_start(obj, &pose0, shape, &link, opts)?;
        if start != StartState::Clear {
            return Ok(Some(stopped_at_start(g0, start, opts)));
        }
        let pose_at = |t: f64| {
            Isometry::rotation_wrt_point(UnitQuaternion::from_axis_angle(&a, t), p) * pose0
        };
        // Largest angle whose chord bound 2 R sin(angle / 2) stays within the excess gap.
        let step =
            |excess: f64| (excess < 2.0 * lever).then(|| 2.0 * (excess / (2.0 * lever)).asin());
        let hit = advance(obj, shape, &pose_at, 0.0, g0, max_abs, 1, opts, step)?;
        Ok(hit.map(|h| CastHit {
            travel: sign * h.travel,
            ..h
        }))
    })
}

/// General conservative advancement along any path `pose_at(t)`, `t` in `[0, t_max]`, of the
/// link in the common frame (e.g. a Barrett distal link driven by the coupled proximal and
/// distal joints), given `speed_bound`: an upper bound on how far (metres) any point of the
/// link moves per unit of `t`. Returns the largest safe `t` as in [`cast_rotation`].
pub fn cast_path(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    pose_at: &dyn Fn(f64) -> Isometry<Real>,
    t_max: f64,
    speed_bound: f64,
    opts: &CollisionOptions,
) -> Result<Option<CastHit>, CollisionError> {
    guarded("cast_path", || {
        opts.validate()?;
        check_pose("obj_pose", obj_pose)?;
        if !(t_max.is_finite() && t_max >= 0.0 && speed_bound.is_finite() && speed_bound >= 0.0) {
            return Err(CollisionError::InvalidInput(format!(
                "t_max and speed_bound must be finite and >= 0, got {t_max} and {speed_bound}"
            )));
        }
        let link = LinkFeatures::of(shape.as_ref(), false)?;
        let shape = shape.as_ref();
        let local = |t: f64| obj_pose.inv_mul(&pose_at(t));
        let pose0 = local(0.0);
        check_pose("pose_at(0)", &pose0)?;
        let (g0, start) = classify_start(obj, &pose0, shape, &link, opts)?;
        if start != StartState::Clear {
            return Ok(Some(stopped_at_start(g0, start, opts)));
        }
        let step = |excess: f64| (speed_bound > 0.0).then(|| excess / speed_bound);
        advance(obj, shape, &local, 0.0, g0, t_max, 1, opts, step)
    })
}

/// All contacts between the link and the object with gap <= `threshold_m` (metres), object
/// frame, GraspIt!-style: candidates are the link's vertices (sampled points for capsules)
/// projected on the mesh, the mesh vertices near the link projected on the link, and the
/// closest pair of every mesh triangle near the link; candidates within
/// [`CONTACT_MERGE_DISTANCE_M`] of a closer one are dropped. A flat link face on a flat region
/// therefore gives the corners of the overlap (several points), not one.
///
/// Normals point into the object. Separated points: the direction from the link point to the
/// object point (the contact normal of a convex link, on an edge or vertex as on a face), snapped
/// to the exact face normal when it agrees with it. Touching or penetrating points: the face
/// normal, or the pseudo-normal on an edge or vertex (watertight objects). Empty when the link is far,
/// or entirely inside a closed object (see [`penetration_depth`]).
pub fn contacts(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    shape_pose: &Isometry<Real>,
    threshold_m: f64,
) -> Result<Vec<ContactPoint>, CollisionError> {
    contacts_impl(obj, obj_pose, shape, shape_pose, threshold_m, None)
}

/// [`contacts`] for a caller that has already found the link within `threshold_m` of the object
/// and the mesh triangles that can be within `threshold_m` of it (indices into the object's
/// triangles; any superset is fine): skips the gap test and the triangle search. Same result
/// as [`contacts`] when `triangles` holds every triangle within the threshold.
pub fn contacts_near_triangles(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    shape_pose: &Isometry<Real>,
    threshold_m: f64,
    triangles: &[u32],
) -> Result<Vec<ContactPoint>, CollisionError> {
    contacts_impl(
        obj,
        obj_pose,
        shape,
        shape_pose,
        threshold_m,
        Some(triangles),
    )
}

fn contacts_impl(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    shape_pose: &Isometry<Real>,
    threshold_m: f64,
    near: Option<&[u32]>,
) -> Result<Vec<ContactPoint>, CollisionError> {
    guarded("contacts", || {
        check_pose("obj_pose", obj_pose)?;
        check_pose("shape_pose", shape_pose)?;
        if !(threshold_m.is_finite() && threshold_m >= 0.0) {
            return Err(CollisionError::InvalidInput(format!(
                "threshold_m must be finite and >= 0, got {threshold_m}"
            )));
        }
        let link = LinkFeatures::of(shape.as_ref(), true)?;
        let pose = obj_pose.inv_mul(shape_pose);
        let shape = shape.as_ref();
        let mesh = obj.mesh();
        if near.is_none() && gap(obj, &pose, shape)? > threshold_m {
            return Ok(Vec::new());
        }
        let id = Isometry::identity();
        let mut cands: Vec<Candidate> = Vec::new();

        // With a candidate list, link points farther than threshold + radius from the box of
        // every candidate triangle cannot be within reach of any triangle: skip their search.
        let near_box = match near {
            Some([]) => return Ok(Vec::new()),
            Some(t) => {
                let mut b = mesh.triangle(t[0]).local_aabb();
                for &ti in &t[1..] {
                    b.merge(&mesh.triangle(ti).local_aabb());
                }
                Some(b.loosened(threshold_m + link.radius))
            }
            None => None,
        };
        // (1) Link vertices (or capsule / ball sample centres) onto the mesh.
        for (li, lp) in link.points.iter().enumerate() {
            let c = pose * lp;
            if near_box.is_some_and(|b| !b.contains_local_point(&c)) {
                continue;
            }
            let Some((proj, (tri, loc))) = mesh.project_local_point_and_get_location_with_max_dist(
                &c,
                true,
                threshold_m + link.radius,
            ) else {
                continue;
            };
            let dv = proj.point - c;
            let dist = dv.norm();
            let inside = proj.is_inside && obj.is_watertight();
            let (g, link_pt) = if link.radius == 0.0 {
                (if inside { -dist } else { dist }, c)
            } else {
                let u = if dist > 0.0 {
                    dv / dist
                } else {
                    Vector::zeros()
                };
                if inside {
                    (-(dist + link.radius), c - u * link.radius)
                } else {
                    (dist - link.radius, c + u * link.radius)
                }
            };
            if g <= threshold_m {
                cands.push(Candidate {
                    obj_pt: proj.point,
                    link_pt,
                    gap: g,
                    class: 0,
                    key: li as u32,
                    tri,
                    loc,
                });
            }
        }

        // (2) and (3): mesh triangles near the link.
        let tris: Vec<u32> = match near {
            Some(t) => t.to_vec(),
            None => mesh
                .bvh()
                .intersect_aabb(&shape.compute_aabb(&pose).loosened(threshold_m))
                .collect(),
        };
        // Exact prefilters: a mesh vertex or triangle farther than the threshold from the
        // link's local box (its separation along the box axes, a lower bound on the distance)
        // cannot give a candidate, so its projection / contact query is skipped.
        let local = shape.compute_local_aabb().loosened(threshold_m);
        let inv = pose.inverse();
        let (rot_inv, tr_inv) = (
            inv.rotation.to_rotation_matrix().into_inner(),
            inv.translation.vector,
        );
        // Each mesh vertex projected once: its class-1 candidate, if within the threshold, and
        // for a separated one the unit direction from its link point to it.
        let mut seen_vertex = VertexMap::default();
        // (balls take parry's dedicated contact query, not the GJK below)
        let support = shape
            .as_ball()
            .is_none()
            .then(|| shape.as_support_map())
            .flatten();
        let mut beyond = SeparatingAxes::default();
        for &ti in &tris {
            let idx = mesh.indices()[ti as usize];
            // (a rotation matrix, not a quaternion turn per vertex: on a mesh of long bands the
            // turns of the ~600 candidate triangles per link were a quarter of the search)
            let to_local =
                |vi: u32| Point::from(rot_inv * mesh.vertices()[vi as usize].coords + tr_inv);
            let vl = [to_local(idx[0]), to_local(idx[1]), to_local(idx[2])];
            for (k, &vi) in idx.iter().enumerate() {
                if !local.contains_local_point(&vl[k]) {
                    continue;
                }
                if let Some(seen) = seen_vertex.get(&vi) {
                    // (the vertex's candidate on its lowest-numbered triangle, whatever order
                    // the triangles come in: every triangle at a vertex within the threshold
                    // is within it too, so in the list)
                    if let Some(c) = seen.cand.map(|i| &mut cands[i]) {
                        if ti < c.tri {
                            (c.tri, c.loc) = (ti, TrianglePointLocation::OnVertex(k as u32));
                        }
                    }
                    continue;
                }
                let q = mesh.vertices()[vi as usize];
                if beyond.separates_point(&q, threshold_m) {
                    // (as projected and found beyond the threshold, without the projection)
                    seen_vertex.insert(
                        vi,
                        SeenVertex {
                            dir: None,
                            cand: None,
                        },
                    );
                    continue;
                }
                let proj = shape.project_point(&pose, &q, false);
                let dist = (proj.point - q).norm();
                let g = if proj.is_inside { -dist } else { dist };
                let within = g <= threshold_m;
                seen_vertex.insert(
                    vi,
                    SeenVertex {
                        dir: (within && g > SEPARATED_GAP_M).then(|| (q - proj.point) / dist),
                        cand: within.then_some(cands.len()),
                    },
                );
                if within {
                    let loc = TrianglePointLocation::OnVertex(k as u32);
                    cands.push(Candidate {
                        obj_pt: q,
                        link_pt: proj.point,
                        gap: g,
                        class: 1,
                        key: vi,
                        tri: ti,
                        loc,
                    });
                }
            }
            if beyond_box(&local, &vl) {
                continue;
            }
            let tri = mesh.triangle(ti);
            // (object point, link point, both in the object frame; gap)
            let mut pair = None;
            if let Some(sm) = support {
                if beyond.separates(&tri, threshold_m) {
                    continue;
                }
                if closest_at_vertex(&tri, &idx, &seen_vertex) {
                    continue;
                }
                // What `query::contact` computes for this pair, step for step (the same GJK
                // call, then EPA only for an overlap), keeping GJK's separating direction
                // when it finds the pair farther apart than the threshold.
                let pos12 = id.inv_mul(&pose);
                let dir = Unit::try_new(pos12.translation.vector, DEFAULT_EPSILON)
                    .unwrap_or(Vector::x_axis());
                let mut simplex = gjk::VoronoiSimplex::new();
                simplex.reset(gjk::CSOPoint::from_shapes(&pos12, &tri, sm, &dir));
                match gjk::closest_points(&pos12, &tri, sm, threshold_m, true, &mut simplex) {
                    gjk::GJKResult::NoIntersection(u) => {
                        beyond.push(sm, &pose, u.into_inner());
                        continue;
                    }
                    gjk::GJKResult::ClosestPoints(p1, p2, n1) => {
                        // (`query::contact`'s frames: both points in the object frame)
                        let link_pt = pose * pos12.inverse_transform_point(&p2);
                        pair = Some((id * p1, link_pt, (p2 - p1).dot(&n1)));
                    }
                    _ => {}
                }
            }
            let pair =
                pair.or_else(
                    || match query::contact(&id, &tri, &pose, shape, threshold_m) {
                        Ok(Some(c)) => Some((c.point1, c.point2, c.dist)),
                        _ => None,
                    },
                );
            if let Some((obj_pt, link_pt, gap)) = pair {
                let (_, loc) = tri.project_local_point_and_get_location(&obj_pt, false);
                cands.push(Candidate {
                    obj_pt,
                    link_pt,
                    gap,
                    class: 2,
                    key: ti,
                    tri: ti,
                    loc,
                });
            }
        }

        // Closest first; on (numerically) equal gaps prefer link vertices, then mesh vertices,
        // so that a face-on contact keeps the corners of the overlap; then by index, so that
        // the contacts do not depend on the order the triangles came in (the search's tree).
        cands.sort_by_key(|c| ((c.gap / 1e-9).round() as i64, c.class, c.key));
        let link_center = pose * Point::origin();
        let mut out: Vec<ContactPoint> = Vec::new();
        for c in &cands {
            if out
                .iter()
                .any(|o| (o.point_on_object - c.obj_pt).norm() < CONTACT_MERGE_DISTANCE_M)
            {
                continue;
            }
            out.push(ContactPoint {
                point_on_object: c.obj_pt,
                normal_into_object: object_normal(obj, c, &link_center),
                point_on_link: pose.inverse_transform_point(&c.link_pt),
                gap_m: c.gap,
            });
        }
        Ok(out)
    })
}

/// Is the triangle `v` beyond the box along one of the box's axes (both in the box's frame)?
/// Then it is farther from anything in the box than the box is loosened by.
pub(crate) fn beyond_box(b: &parry3d_f64::bounding_volume::Aabb, v: &[Point<Real>; 3]) -> bool {
    (0..3).any(|a| {
        v[0][a].min(v[1][a]).min(v[2][a]) > b.maxs[a]
            || v[0][a].max(v[1][a]).max(v[2][a]) < b.mins[a]
    })
}

/// Least slope (metres of gap per metre along an edge) that makes a triangle vertex its unique
/// closest point to the link in [`closest_at_vertex`]: far above GJK's tolerance, so the GJK
/// pair of the triangle is that vertex's own to rounding.
const VERTEX_MIN_SLOPE: f64 = 1e-3;

/// Is the triangle's closest point to the (convex) link one of its vertices, already a class-1
/// candidate? The gap to a convex set is convex, with gradient `n` (the unit direction from
/// the vertex's link point to it) outside the set: a vertex whose gap rises along both edges
/// (`n . (w - v) > 0`) is the triangle's unique closest point. The triangle's own candidate
/// would then be that vertex's pair again, at the same gap, and sort after it (class 1 before
/// 2), so it is never kept: its search (a GJK run) is skipped. On a finely meshed curved
/// surface under a link this is a third to a half of the triangles within the threshold.
fn closest_at_vertex(tri: &parry3d_f64::shape::Triangle, idx: &[u32; 3], seen: &VertexMap) -> bool {
    let v = [tri.a, tri.b, tri.c];
    (0..3).any(|k| {
        let Some(n) = seen.get(&idx[k]).and_then(|s| s.dir) else {
            return false;
        };
        [(k + 1) % 3, (k + 2) % 3].iter().all(|&j| {
            let e = v[j] - v[k];
            n.dot(&e) > VERTEX_MIN_SLOPE * e.norm()
        })
    })
}

/// How deep (metres) the link is in the object; 0 when separated. The larger of parry's
/// deepest per-triangle penetration and (watertight objects) the distance to the surface of the
/// deepest link vertex inside the object, so a link entirely inside a closed object is not
/// reported as 0. A lower bound on the true (minimum separating translation) depth, exact for
/// a link sunk flat through one face.
pub fn penetration_depth(
    obj: &GraspObject,
    obj_pose: &Isometry<Real>,
    shape: &SharedShape,
    shape_pose: &Isometry<Real>,
) -> Result<f64, CollisionError> {
    guarded("penetration_depth", || {
        check_pose("obj_pose", obj_pose)?;
        check_pose("shape_pose", shape_pose)?;
        let link = LinkFeatures::of(shape.as_ref(), true)?;
        let pose = obj_pose.inv_mul(shape_pose);
        let shape = shape.as_ref();
        let g = gap(obj, &pose, shape)?;
        if g > 0.0 && !link.enclosed(obj, &pose) {
            return Ok(0.0);
        }
        let mut depth: f64 = 0.0;
        if g <= 0.0 {
            if let Ok(Some(c)) =
                query::contact(&Isometry::identity(), obj.mesh(), &pose, shape, 0.0)
            {
                depth = depth.max(-c.dist);
            }
        }
        if obj.is_watertight() {
            for lp in &link.points {
                let c = pose * lp;
                let (proj, _) = obj.mesh().project_local_point_and_get_location(&c, true);
                let dist = (proj.point - c).norm();
                let d = if proj.is_inside {
                    dist + link.radius
                } else {
                    link.radius - dist
                };
                depth = depth.max(d);
            }
        }
        Ok(depth.max(0.0))
    })
}

// ---------------------------------------------------------------------------------------------

/// The points of a convex link that bound it: vertices (cuboid, polyhedron), or the centres of
/// the spheres it is swept from (capsule, ball) with their radius. Local frame.
struct LinkFeatures {
    points: Vec<Point<Real>>,
    radius: f64,
}

impl LinkFeatures {
    /// `sample`: capsules get points along their axis (<= 3 mm apart) for contact search;
    /// otherwise just the two end centres, which bound the lever arm (distance is convex).
    fn of(shape: &dyn Shape, sample: bool) -> Result<Self, CollisionError> {
        let bad = |m: String| Err(CollisionError::UnsupportedShape(m));
        let finite = |p: &Point<Real>| p.coords.iter().all(|c| c.is_finite());
        match shape.as_typed_shape() {
            TypedShape::Cuboid(c) => {
                let h = c.half_extents;
                if !h.iter().all(|v| v.is_finite() && *v > 0.0) {
                    return bad(format!(
                        "cuboid half extents must be finite and > 0, got {h:?}"
                    ));
                }
                let points = (0..8)
                    .map(|i| {
                        let s = |bit: i32, v: f64| if i & bit != 0 { v } else { -v };
                        Point::new(s(1, h.x), s(2, h.y), s(4, h.z))
                    })
                    .collect();
                Ok(Self {
                    points,
                    radius: 0.0,
                })
            }
            TypedShape::ConvexPolyhedron(p) => {
                if p.points().is_empty() || !p.points().iter().all(finite) {
                    return bad("convex polyhedron with no or non-finite points".into());
                }
                Ok(Self {
                    points: p.points().to_vec(),
                    radius: 0.0,
                })
            }
            TypedShape::Capsule(c) => {
                let (a, b, r) = (c.segment.a, c.segment.b, c.radius);
                if !(finite(&a) && finite(&b) && r.is_finite() && r >= 0.0) {
                    return bad(format!(
                        "capsule with non-finite ends or invalid radius {r}"
                    ));
                }
                let n = if sample {
                    ((b - a).norm() / CONTACT_MERGE_DISTANCE_M)
                        .ceil()
                        .clamp(1.0, 64.0) as usize
                } else {
                    1
                };
                let points = (0..=n)
                    .map(|i| a + (b - a) * (i as f64 / n as f64))
                    .collect();
                Ok(Self { points, radius: r })
            }
            TypedShape::Ball(b) => {
                if !(b.radius.is_finite() && b.radius > 0.0) {
                    return bad(format!(
                        "ball radius must be finite and > 0, got {}",
                        b.radius
                    ));
                }
                Ok(Self {
                    points: vec![Point::origin()],
                    radius: b.radius,
                })
            }
            _ => bad(format!(
                "{:?}; use a Cuboid, Capsule, ConvexPolyhedron or Ball",
                shape.shape_type()
            )),
        }
    }

    /// Largest distance (metres) of the link from the axis (point `p`, unit `a`), object frame.
    fn lever_arm(&self, pose: &Isometry<Real>, p: &Point<Real>, a: &Unit<Vector<Real>>) -> f64 {
        self.points
            .iter()
            .map(|lp| {
                let v = pose * lp - p;
                (v - a.into_inner() * v.dot(a)).norm()
            })
            .fold(0.0, f64::max)
            + self.radius
    }

    /// True when the link is entirely inside a watertight object (call only when the gap is > 0:
    /// then one point decides for the whole link).
    fn enclosed(&self, obj: &GraspObject, pose: &Isometry<Real>) -> bool {
        if !obj.is_watertight() {
            return false;
        }
        let c = pose * self.points[0];
        obj.mesh()
            .project_local_point_and_get_location(&c, true)
            .0
            .is_inside
    }
}

/// A few directions (object frame) that separated the link from earlier triangles, with the
/// link's extent along each: a triangle beyond the link along one of them by more than the
/// threshold cannot be within it (neighbouring triangles mostly share their separating axis).
#[derive(Default)]
struct SeparatingAxes {
    axes: [(Vector<Real>, f64, f64); SEPARATING_AXES],
    len: usize,
    next: usize,
}

/// Separating axes kept per link in the contact search.
const SEPARATING_AXES: usize = 4;
/// Extra separation (metres) the cached axes must show over the threshold: far beyond the
/// rounding of the dot products, so a triangle they skip is one parry's query rejects too.
const SEPARATION_MARGIN_M: f64 = 1e-9;

impl SeparatingAxes {
    fn separates(&self, tri: &parry3d_f64::shape::Triangle, threshold_m: f64) -> bool {
        let m = threshold_m + SEPARATION_MARGIN_M;
        self.axes[..self.len].iter().any(|(u, lo, hi)| {
            let (a, b, c) = (
                u.dot(&tri.a.coords),
                u.dot(&tri.b.coords),
                u.dot(&tri.c.coords),
            );
            a.min(b).min(c) - hi > m || lo - a.max(b).max(c) > m
        })
    }

    /// Is the point beyond the link along one of the axes by more than the threshold?
    fn separates_point(&self, q: &Point<Real>, threshold_m: f64) -> bool {
        let m = threshold_m + SEPARATION_MARGIN_M;
        self.axes[..self.len].iter().any(|(u, lo, hi)| {
            let a = u.dot(&q.coords);
            a - hi > m || lo - a > m
        })
    }

    /// Adds the unit `u` with the extent of the link (support map `sm` at `pose`) along it.
    fn push(
        &mut self,
        sm: &dyn parry3d_f64::shape::SupportMap,
        pose: &Isometry<Real>,
        u: Vector<Real>,
    ) {
        let ext = |v: Vector<Real>| {
            v.dot(&(pose * sm.local_support_point(&pose.inverse_transform_vector(&v))).coords)
        };
        self.axes[self.next] = (u, -ext(-u), ext(u));
        self.next = (self.next + 1) % SEPARATING_AXES;
        self.len = (self.len + 1).min(SEPARATING_AXES);
    }
}

/// The contact search's vertices by id, hashed by a multiplication (std's SipHash was about
/// 3 % of a simulation on an 82k-triangle ball). Deterministic; only looked up, never iterated.
type VertexMap = std::collections::HashMap<u32, SeenVertex, std::hash::BuildHasherDefault<IdHash>>;

#[derive(Default)]
struct IdHash(u64);

impl std::hash::Hasher for IdHash {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(b)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
    }
    fn write_u32(&mut self, i: u32) {
        self.0 = (self.0 ^ u64::from(i)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// A mesh vertex the contact search has projected onto the link.
struct SeenVertex {
    /// Separated and within the threshold: the unit direction from its link point to it.
    dir: Option<Vector<Real>>,
    /// Within the threshold: its class-1 candidate (index).
    cand: Option<usize>,
}

struct Candidate {
    obj_pt: Point<Real>,
    link_pt: Point<Real>, // object frame
    gap: f64,
    /// 0: a link point onto the mesh, 1: a mesh vertex onto the link, 2: a triangle's pair.
    class: u8,
    /// Ties broken by: the link point's, the vertex's or the triangle's index.
    key: u32,
    tri: u32,
    loc: TrianglePointLocation,
}

fn object_normal(
    obj: &GraspObject,
    c: &Candidate,
    link_center: &Point<Real>,
) -> Unit<Vector<Real>> {
    let mesh = obj.mesh();
    let face = mesh.triangle(c.tri).normal(); // outward when watertight
    let orient_in = |n: Unit<Vector<Real>>, v: Vector<Real>| if n.dot(&v) >= 0.0 { n } else { -n };
    // Separated: the link-to-object line is the contact normal of a convex link (on an edge or
    // vertex as on a face); snapped to the exact face normal when it agrees with it.
    if c.gap > SEPARATED_GAP_M {
        let u = Unit::new_normalize(c.obj_pt - c.link_pt);
        return match face {
            Some(n) if n.dot(&u).abs() > 1.0 - 1e-9 => orient_in(n, *u),
            _ => u,
        };
    }
    // Touching or penetrating: the mesh's own (pseudo-)normal at the point.
    let pseudo = |v: Vector<Real>| Unit::try_new(v, 1e-12);
    let outward = match c.loc {
        TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => face,
        TrianglePointLocation::OnEdge(i, _) | TrianglePointLocation::OnVertex(i) => {
            let pn = mesh
                .pseudo_normals_if_oriented()
                .and_then(|pn| match c.loc {
                    TrianglePointLocation::OnEdge(..) => {
                        pseudo(pn.edges_pseudo_normal[c.tri as usize][i as usize])
                    }
                    _ => pseudo(
                        pn.vertices_pseudo_normal
                            [mesh.indices()[c.tri as usize][i as usize] as usize],
                    ),
                });
            pn.or(face)
        }
    };
    match outward {
        Some(n) if obj.is_watertight() => -n,
        // Orientation unknown: point from the link's side of the surface into it.
        Some(n) => orient_in(n, c.obj_pt - link_center),
        None => Unit::try_new(c.obj_pt - link_center, 1e-15).unwrap_or(-Vector::z_axis()),
    }
}

fn gap(obj: &GraspObject, pose: &Isometry<Real>, shape: &dyn Shape) -> Result<f64, CollisionError> {
    query::distance(&Isometry::identity(), obj.mesh(), pose, shape).map_err(|_| {
        CollisionError::UnsupportedShape(
            "parry has no distance query for this shape and a TriMesh".into(),
        )
    })
}

fn classify_start(
    obj: &GraspObject,
    pose: &Isometry<Real>,
    shape: &dyn Shape,
    link: &LinkFeatures,
    opts: &CollisionOptions,
) -> Result<(f64, StartState), CollisionError> {
    let g = gap(obj, pose, shape)?;
    Ok(if g <= 0.0 || link.enclosed(obj, pose) {
        (0.0, StartState::Penetrating)
    } else if g <= opts.target_gap_m + opts.gap_tolerance_m {
        (g, StartState::InContact)
    } else {
        (g, StartState::Clear)
    })
}

fn stopped_at_start(g: f64, start: StartState, opts: &CollisionOptions) -> CastHit {
    let converged =
        start == StartState::InContact && g >= opts.target_gap_m - overshoot_slack(opts);
    CastHit {
        travel: 0.0,
        gap_m: g,
        start,
        converged,
        iterations: 1,
    }
}

/// Gap shortfall below the target still counted as on target (query round-off, metres).
fn overshoot_slack(opts: &CollisionOptions) -> f64 {
    1e-3 * opts.gap_tolerance_m
}

/// Conservative advancement from a safe `t` with gap `g`: `step(excess)` is the largest advance
/// that cannot close more than `excess` of gap (`None`: nothing reachable, the rest is free).
#[allow(clippy::too_many_arguments)]
fn advance(
    obj: &GraspObject,
    shape: &dyn Shape,
    pose_at: &dyn Fn(f64) -> Isometry<Real>,
    mut t: f64,
    mut g: f64,
    t_max: f64,
    mut iterations: usize,
    opts: &CollisionOptions,
    step: impl Fn(f64) -> Option<f64>,
) -> Result<Option<CastHit>, CollisionError> {
    loop {
        let excess = g - opts.target_gap_m;
        if excess <= opts.gap_tolerance_m {
            let converged = excess >= -overshoot_slack(opts);
            return Ok(Some(CastHit {
                travel: t,
                gap_m: g,
                start: StartState::Clear,
                converged,
                iterations,
            }));
        }
        let Some(dt) = step(excess) else {
            return Ok(None);
        };
        if t + dt >= t_max {
            return Ok(None);
        }
        if iterations >= opts.max_iterations {
            return Ok(Some(CastHit {
                travel: t,
                gap_m: g,
                start: StartState::Clear,
                converged: false,
                iterations,
            }));
        }
        t += dt;
        g = gap(obj, &pose_at(t), shape)?;
        iterations += 1;
    }
}

fn check_pose(name: &str, pose: &Isometry<Real>) -> Result<(), CollisionError> {
    let q = pose.rotation.coords;
    let ok = pose.translation.vector.iter().all(|v| v.is_finite())
        && q.iter().all(|v| v.is_finite())
        && (q.norm() - 1.0).abs() < 1e-6;
    if ok {
        Ok(())
    } else {
        Err(CollisionError::InvalidInput(format!(
            "{name} must be finite with a unit quaternion, got {pose:?}"
        )))
    }
}

fn unit(name: &str, v: &Vector<Real>) -> Result<Unit<Vector<Real>>, CollisionError> {
    if v.iter().all(|c| c.is_finite()) {
        if let Some(u) = Unit::try_new(*v, 1e-12) {
            return Ok(u);
        }
    }
    Err(CollisionError::InvalidInput(format!(
        "{name} must be a finite non-zero vector, got {v:?}"
    )))
}

/// Runs a query, turning a parry panic (degenerate geometry) into an error instead of unwinding
/// through a rayon worker.
pub(crate) fn guarded<T>(
    what: &str,
    f: impl FnOnce() -> Result<T, CollisionError>,
) -> Result<T, CollisionError> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(CollisionError::Geometry(format!(
            "{what}: parry panicked on this configuration"
        )))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::test_meshes::{cube, cuboid, icosphere, thin_plate_x};
    use parry3d_f64::na::{Translation3, UnitQuaternion, Vector3};
    use std::f64::consts::PI;

    fn opts() -> CollisionOptions {
        CollisionOptions::default()
    }

    fn at(x: f64, y: f64, z: f64) -> Isometry<Real> {
        Isometry::translation(x, y, z)
    }

    fn cube_obj(side: f64) -> GraspObject {
        let (v, t) = cube([0.0; 3], side);
        GraspObject::new(v, t).unwrap()
    }

    /// A closed torus (ring radius `r_ring`, tube radius `r_tube`, `n` x `m` quads), z axis.
    fn torus(r_ring: f64, r_tube: f64, n: u32, m: u32) -> GraspObject {
        let mut v = Vec::new();
        for i in 0..n {
            let a = 2.0 * PI * i as f64 / n as f64;
            for j in 0..m {
                let b = 2.0 * PI * j as f64 / m as f64;
                let rr = r_ring + r_tube * b.cos();
                v.push([rr * a.cos(), rr * a.sin(), r_tube * b.sin()]);
            }
        }
        let id = |i: u32, j: u32| (i % n) * m + (j % m);
        let mut t = Vec::new();
        for i in 0..n {
            for j in 0..m {
                t.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                t.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        GraspObject::new(v, t).unwrap()
    }

    /// A chamfered finger-like prism (Barrett distal profile, metres).
    fn finger_prism() -> SharedShape {
        let prof = [
            (-64.0, 4.0, 11.5),
            (-60.0, 10.7, 11.5),
            (-8.0, 10.7, 11.5),
            (0.0, 7.0, 9.0),
            (2.0, 2.0, 9.0),
            (2.0, -3.0, 9.0),
            (-3.0, -7.0, 9.0),
            (-10.0, -9.3, 11.5),
            (-60.0, -9.3, 11.5),
            (-64.0, -4.0, 11.5),
        ];
        let pts: Vec<Point<Real>> = prof
            .iter()
            .flat_map(|&(x, y, w)| {
                [Point::new(x, y, -w), Point::new(x, y, w)].map(|p| Point::from(p.coords * 1e-3))
            })
            .collect();
        SharedShape::convex_hull(&pts).unwrap()
    }

    /// Poses of `shape` placed just off the object's surface (gaps up to ~0.3 mm, some
    /// overlapping), by a seeded walk: turned at random, then moved along the surface normal.
    fn near_poses(
        obj: &GraspObject,
        shape: &SharedShape,
        n: usize,
        seed: u64,
    ) -> Vec<Isometry<Real>> {
        let mut rnd = crate::testing::uniform(seed);
        let mut out = Vec::new();
        while out.len() < n {
            let ti = (rnd() * obj.triangles().len() as f64) as u32;
            let tri = obj.mesh().triangle(ti);
            let c = tri.center();
            let nrm = tri.normal().unwrap().into_inner();
            let rot = UnitQuaternion::from_scaled_axis(
                Vector::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 6.0,
            );
            let mut pose = Isometry::from_parts(c.coords.into(), rot);
            // Push the link out along the normal until it clears, then back by a little.
            for _ in 0..200 {
                let d = query::distance(&Isometry::identity(), obj.mesh(), &pose, shape.as_ref())
                    .unwrap();
                if d > 0.0 {
                    break;
                }
                pose.translation.vector += nrm * 1e-3;
            }
            let d =
                query::distance(&Isometry::identity(), obj.mesh(), &pose, shape.as_ref()).unwrap();
            pose.translation.vector -= nrm * (d - 3e-4 * rnd());
            out.push(pose);
        }
        out
    }

    /// A concave and a finely meshed convex object (torus, sphere), and two links (a finger
    /// prism, a box): the contact search's test cases.
    fn fine_objects_and_links() -> ([GraspObject; 2], [SharedShape; 2]) {
        let sphere = icosphere([0.0; 3], 0.04, 4);
        (
            [
                torus(0.05, 0.02, 96, 48),
                GraspObject::new(sphere.0, sphere.1).unwrap(),
            ],
            [finger_prism(), SharedShape::cuboid(0.03, 0.01, 0.012)],
        )
    }

    #[test]
    fn contact_search_skips_only_triangles_beyond_the_threshold() {
        // Concave and finely meshed objects; the cached separating axes may skip a triangle
        // (or a vertex's projection) only when parry's exact distance to it exceeds the
        // threshold, and every triangle within the threshold still yields a contact near its
        // closest point.
        let th = 2e-4;
        let (objects, shapes) = fine_objects_and_links();
        let id = Isometry::identity();
        let (mut skipped, mut near, mut vertices) = (0, 0, 0);
        for (oi, obj) in objects.iter().enumerate() {
            for (si, shape) in shapes.iter().enumerate() {
                let sm = shape.as_support_map().unwrap();
                for pose in near_poses(obj, shape, 12, (oi * 7 + si) as u64) {
                    let mut axes = SeparatingAxes::default();
                    for ti in 0..obj.triangles().len() as u32 {
                        let tri = obj.mesh().triangle(ti);
                        let d = query::distance(&id, &tri, &pose, shape.as_ref()).unwrap();
                        for q in [tri.a, tri.b, tri.c] {
                            if axes.separates_point(&q, th) {
                                let p = shape.project_point(&pose, &q, true);
                                let dq = (p.point - q).norm();
                                assert!(dq > th, "skipped a vertex at {dq} m <= threshold");
                                vertices += 1;
                            }
                        }
                        if axes.separates(&tri, th) {
                            assert!(d > th, "skipped a triangle at {d} m <= threshold");
                            skipped += 1;
                        } else if d > th && d < 3e-3 {
                            let u = (pose.translation.vector - tri.center().coords).normalize();
                            axes.push(sm, &pose, u);
                        }
                    }
                    let cs = contacts(obj, &id, shape, &pose, th).unwrap();
                    for ti in 0..obj.triangles().len() as u32 {
                        let tri = obj.mesh().triangle(ti);
                        if let Ok(Some(c)) = query::contact(&id, &tri, &pose, shape.as_ref(), th) {
                            if c.dist <= th - 1e-9 {
                                near += 1;
                                assert!(
                                    cs.iter().any(|k| (k.point_on_object - c.point1).norm()
                                        < CONTACT_MERGE_DISTANCE_M + 1e-9
                                        && k.gap_m <= c.dist + 1e-9),
                                    "triangle {ti} at {} m has no contact",
                                    c.dist
                                );
                            }
                        }
                    }
                }
            }
        }
        assert!(
            skipped > 100 && near > 20 && vertices > 300,
            "skipped {skipped} triangles and {vertices} vertices, near {near}"
        );
    }

    /// The contacts do not depend on the order the triangles come in, nor on how loose the
    /// superset is: `contacts_near_triangles` over every triangle within a few millimetres, in
    /// the search's order, reversed, and interleaved from both ends, and over only the
    /// triangles within the threshold (by parry's distance) gives what `contacts` gives.
    #[test]
    fn contacts_do_not_depend_on_the_triangles_order() {
        let th = 2e-4;
        let (objects, shapes) = fine_objects_and_links();
        let id = Isometry::identity();
        let mut n = 0;
        for (oi, obj) in objects.iter().enumerate() {
            for (si, shape) in shapes.iter().enumerate() {
                for pose in near_poses(obj, shape, 24, (oi * 5 + si + 60) as u64) {
                    let reference = contacts(obj, &id, shape, &pose, th).unwrap();
                    let near: Vec<u32> = obj
                        .mesh()
                        .bvh()
                        .intersect_aabb(&shape.compute_aabb(&pose).loosened(3e-3))
                        .collect();
                    let reversed: Vec<u32> = near.iter().rev().copied().collect();
                    let interleaved: Vec<u32> = (0..near.len())
                        .map(|i| match i % 2 {
                            0 => near[i / 2],
                            _ => near[near.len() - 1 - i / 2],
                        })
                        .collect();
                    let within: Vec<u32> = near
                        .iter()
                        .copied()
                        .filter(|&t| {
                            let tri = obj.mesh().triangle(t);
                            query::distance(&id, &tri, &pose, shape.as_ref()).unwrap() <= th
                        })
                        .collect();
                    if within.is_empty() {
                        continue;
                    }
                    for list in [&near, &reversed, &interleaved, &within] {
                        let got = contacts_near_triangles(obj, &id, shape, &pose, th, list);
                        assert_eq!(got.unwrap(), reference, "object {oi} link {si}");
                    }
                    n += reference.len();
                }
            }
        }
        assert!(n >= 50, "{n} contacts");
    }

    #[test]
    fn a_triangle_skipped_for_its_vertex_has_its_closest_point_there() {
        // Finely meshed convex and concave objects, a prism and a box just off them: where
        // `closest_at_vertex` skips a triangle, parry's closest pair of that triangle and the
        // link is at the vertex, at the vertex's own gap.
        let (objects, shapes) = fine_objects_and_links();
        let id = Isometry::identity();
        let (mut skipped, mut kept) = (0, 0);
        for (oi, obj) in objects.iter().enumerate() {
            for (si, shape) in shapes.iter().enumerate() {
                for pose in near_poses(obj, shape, 6, (oi * 5 + si + 40) as u64) {
                    let mut seen = VertexMap::default();
                    for (vi, q) in obj.vertices().iter().enumerate() {
                        let proj = shape.project_point(&pose, q, false);
                        let dist = (proj.point - q).norm();
                        if !proj.is_inside && dist > SEPARATED_GAP_M && dist < 3e-3 {
                            let dir = Some((q - proj.point) / dist);
                            seen.insert(vi as u32, SeenVertex { dir, cand: None });
                        }
                    }
                    for (ti, idx) in obj.triangles().iter().enumerate() {
                        let tri = obj.mesh().triangle(ti as u32);
                        if !closest_at_vertex(&tri, idx, &seen) {
                            kept += 1;
                            continue;
                        }
                        skipped += 1;
                        let Ok(query::ClosestPoints::WithinMargin(p1, p2)) =
                            query::closest_points(&id, &tri, &pose, shape.as_ref(), 1.0)
                        else {
                            panic!("triangle {ti}: no closest pair");
                        };
                        let (k, v) = idx
                            .iter()
                            .map(|&vi| obj.vertices()[vi as usize])
                            .enumerate()
                            .min_by(|a, b| (a.1 - p1).norm().total_cmp(&(b.1 - p1).norm()))
                            .unwrap();
                        let gap_v = (shape.project_point(&pose, &v, false).point - v).norm();
                        assert!(
                            (v - p1).norm() < 1e-7 && ((p2 - p1).norm() - gap_v).abs() < 1e-10,
                            "triangle {ti}: closest point {:?} is {} m from vertex {k}",
                            p1,
                            (v - p1).norm()
                        );
                    }
                }
            }
        }
        assert!(
            skipped > 200 && kept > skipped,
            "skipped {skipped}, kept {kept}"
        );
    }

    #[test]
    fn translation_lands_at_target_gap() {
        // 10 cm cube (top face z = 0.05), 2 cm box 20 cm above, falling: gap 0.14 m at start.
        let obj = cube_obj(0.1);
        let link = SharedShape::cuboid(0.01, 0.01, 0.01);
        let o = opts();
        // Object turned about z (the top face stays put) and the cast done in that frame.
        let obj_pose = Isometry::rotation(Vector3::z() * 0.5);
        let hit = cast_translation(
            &obj,
            &obj_pose,
            &link,
            &at(0.0, 0.0, 0.2),
            &-Vector::z(),
            1.0,
            &o,
        )
        .unwrap()
        .unwrap();
        assert_eq!(hit.start, StartState::Clear);
        assert!(hit.converged);
        assert!(
            (hit.travel - (0.14 - o.target_gap_m)).abs() < 1e-6,
            "{hit:?}"
        );
        assert!((hit.gap_m - o.target_gap_m).abs() < 1e-6, "{hit:?}");
        let g = gap(
            &obj,
            &obj_pose.inv_mul(&at(0.0, 0.0, 0.2 - hit.travel)),
            link.as_ref(),
        )
        .unwrap();
        assert!((g - o.target_gap_m).abs() < 1e-6);

        // Too short, or moving away: free.
        let r = cast_translation(
            &obj,
            &obj_pose,
            &link,
            &at(0.0, 0.0, 0.2),
            &-Vector::z(),
            0.1,
            &o,
        )
        .unwrap();
        assert!(r.is_none());
        let r = cast_translation(
            &obj,
            &obj_pose,
            &link,
            &at(0.0, 0.0, 0.2),
            &Vector::z(),
            1.0,
            &o,
        )
        .unwrap();
        assert!(r.is_none());
    }

    #[test]
    fn translation_of_capsule_and_through_thin_plate() {
        let (v, t) = thin_plate_x([0.0; 3], 0.002, 0.05); // 2 mm plate normal to x
        let plate = GraspObject::new(v, t).unwrap();
        let cap = SharedShape::capsule_z(0.02, 0.005);
        let o = opts();
        let hit = cast_translation(
            &plate,
            &Isometry::identity(),
            &cap,
            &at(-0.3, 0.0, 0.0),
            &Vector::x(),
            1.0,
            &o,
        )
        .unwrap()
        .unwrap();
        let want = 0.3 - 0.001 - 0.005 - o.target_gap_m;
        assert!((hit.travel - want).abs() < 1e-6, "{hit:?} vs {want}");
    }

    #[test]
    fn translation_start_states() {
        let obj = cube_obj(0.1);
        let link = SharedShape::cuboid(0.01, 0.01, 0.01);
        let o = opts();
        let down = -Vector::z();
        // Within the gap window.
        let z = 0.06 + o.target_gap_m + 0.1 * o.gap_tolerance_m;
        let h = cast_translation(
            &obj,
            &Isometry::identity(),
            &link,
            &at(0.0, 0.0, z),
            &down,
            1.0,
            &o,
        )
        .unwrap()
        .unwrap();
        assert_eq!(
            (h.travel, h.start, h.converged),
            (0.0, StartState::InContact, true)
        );
        // Overlapping the surface.
        let h = cast_translation(
            &obj,
            &Isometry::identity(),
            &link,
            &at(0.0, 0.0, 0.055),
            &down,
            1.0,
            &o,
        )
        .unwrap()
        .unwrap();
        assert_eq!((h.travel, h.start), (0.0, StartState::Penetrating));
        // Entirely inside the (watertight) cube: positive surface distance, still penetrating.
        let h = cast_translation(
            &obj,
            &Isometry::identity(),
            &link,
            &at(0.0, 0.0, 0.0),
            &down,
            1.0,
            &o,
        )
        .unwrap()
        .unwrap();
        assert_eq!((h.travel, h.start), (0.0, StartState::Penetrating));
    }

    /// Plate: 2 mm thick, radial at angle `alpha` about z, near face through the z axis,
    /// spanning radii [r1, r2]. Bar: leading face through the z axis, radii [0.01, 0.11].
    fn plate_and_bar(
        alpha: f64,
        r1: f64,
    ) -> (GraspObject, Isometry<Real>, SharedShape, Isometry<Real>) {
        let (r2, w) = (0.15, 0.002);
        let (v, t) = cuboid(
            [(r1 + r2) / 2.0, w / 2.0, 0.0],
            [(r2 - r1) / 2.0, w / 2.0, 0.03],
        );
        let plate = GraspObject::new(v, t).unwrap();
        let plate_pose = Isometry::rotation(Vector3::z() * alpha);
        let bar = SharedShape::cuboid(0.05, 0.005, 0.005);
        let bar_pose = at(0.06, -0.005, 0.0);
        (plate, plate_pose, bar, bar_pose)
    }

    #[test]
    fn rotation_hits_thin_plate_without_tunnelling() {
        // gap(theta) = r1 sin(alpha - theta): contact where r1 sin(alpha - theta) = target.
        let (alpha, r1) = (2.0, 0.05);
        let (plate, plate_pose, bar, bar_pose) = plate_and_bar(alpha, r1);
        let o = opts();
        let (p, z) = (Point::origin(), Vector::z());
        // The naive check "collision-free at the end of the range?" says yes: the plate is tunnelled.
        let end = Isometry::rotation(z * 2.5) * bar_pose;
        assert!(gap(&plate, &plate_pose.inv_mul(&end), bar.as_ref()).unwrap() > 0.0);

        let hit = cast_rotation(&plate, &plate_pose, &bar, &bar_pose, &p, &z, 2.5, &o)
            .unwrap()
            .unwrap();
        let want = alpha - (o.target_gap_m / r1).asin();
        let slack = (o.gap_tolerance_m / r1) * 1.01;
        assert!(hit.converged && hit.start == StartState::Clear, "{hit:?}");
        assert!(
            hit.travel <= want + 1e-9 && hit.travel >= want - slack,
            "{hit:?} vs {want}"
        );
        assert!(
            hit.gap_m >= o.target_gap_m - 1e-9 && hit.gap_m <= o.target_gap_m + o.gap_tolerance_m
        );
        eprintln!("rotation onto plate: {} iterations", hit.iterations);

        // Rotating the other way (negative range) misses the plate over 1.5 rad...
        let r = cast_rotation(&plate, &plate_pose, &bar, &bar_pose, &p, &z, -1.5, &o).unwrap();
        assert!(r.is_none());
        // ...and hits it from behind (its far face at alpha + w / r1-ish) over most of a turn.
        let hit = cast_rotation(
            &plate,
            &plate_pose,
            &bar,
            &bar_pose,
            &p,
            &z,
            -(2.0 * PI - 1.0),
            &o,
        )
        .unwrap()
        .unwrap();
        assert!(
            hit.travel < 0.0 && hit.travel > -(2.0 * PI - alpha),
            "{hit:?}"
        );
        // The same rotation about -z with a positive range is the same motion.
        let hit2 = cast_rotation(
            &plate,
            &plate_pose,
            &bar,
            &bar_pose,
            &p,
            &-z,
            2.0 * PI - 1.0,
            &o,
        )
        .unwrap()
        .unwrap();
        assert!((hit.travel + hit2.travel).abs() < 1e-12);
    }

    #[test]
    fn rotation_with_tight_tolerance_and_offset_axis() {
        // Same scene translated and turned as a whole: the answer must not change.
        let (alpha, r1) = (1.2, 0.05);
        let (plate, plate_pose, bar, bar_pose) = plate_and_bar(alpha, r1);
        let o = CollisionOptions {
            gap_tolerance_m: 1e-8,
            ..opts()
        };
        let world = Isometry::from_parts(
            Translation3::new(0.3, -0.2, 0.1),
            UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1),
        );
        let axis = world.transform_vector(&Vector::z());
        let hit = cast_rotation(
            &plate,
            &(world * plate_pose),
            &bar,
            &(world * bar_pose),
            &world.transform_point(&Point::origin()),
            &axis,
            2.5,
            &o,
        )
        .unwrap()
        .unwrap();
        let want = alpha - (o.target_gap_m / r1).asin();
        assert!((hit.travel - want).abs() < 1e-6, "{hit:?} vs {want}");
    }

    #[test]
    fn cast_path_matches_rotation() {
        let (alpha, r1) = (2.0, 0.05);
        let (plate, plate_pose, bar, bar_pose) = plate_and_bar(alpha, r1);
        let o = opts();
        let pose_at = |t: f64| Isometry::rotation(Vector::z() * t) * bar_pose;
        let lever = (0.11f64.powi(2) + 0.01f64.powi(2)).sqrt();
        let hit = cast_path(&plate, &plate_pose, &bar, &pose_at, 2.5, lever, &o)
            .unwrap()
            .unwrap();
        let want = alpha - (o.target_gap_m / r1).asin();
        assert!(hit.travel <= want + 1e-9 && hit.travel >= want - 1.01 * o.gap_tolerance_m / r1);
    }

    #[test]
    fn face_on_contacts_give_several_points() {
        let obj = cube_obj(0.1);
        let link = SharedShape::cuboid(0.01, 0.01, 0.005);
        let g = 5e-5;
        let local = at(0.01, -0.02, 0.05 + 0.005 + g);
        // Object and link posed together in some world frame: results are in the object frame.
        let obj_pose = Isometry::from_parts(
            Translation3::new(0.2, 0.1, -0.3),
            UnitQuaternion::from_euler_angles(1.0, 0.2, -0.4),
        );
        let cs = contacts(
            &obj,
            &obj_pose,
            &link,
            &(obj_pose * local),
            CONTACT_THRESHOLD_M,
        )
        .unwrap();
        assert!(cs.len() >= 3, "{cs:?}");
        for c in &cs {
            assert!(
                (c.normal_into_object.into_inner() - -Vector::z()).norm() < 1e-9,
                "{c:?}"
            );
            assert!((c.gap_m - g).abs() < 1e-9, "{c:?}");
            assert!((c.point_on_object.z - 0.05).abs() < 1e-9);
            assert!((c.point_on_link.z + 0.005).abs() < 1e-9, "{c:?}");
        }
        // The four link corners are among them.
        for (x, y) in [(0.0, -0.03), (0.02, -0.03), (0.0, -0.01), (0.02, -0.01)] {
            assert!(
                cs.iter()
                    .any(|c| (c.point_on_object - Point::new(x, y, 0.05)).norm() < 1e-9),
                "corner {x},{y}: {cs:?}"
            );
        }
        for (i, a) in cs.iter().enumerate() {
            for b in &cs[i + 1..] {
                assert!((a.point_on_object - b.point_on_object).norm() >= CONTACT_MERGE_DISTANCE_M);
            }
        }
        let q = cs[0].to_quality_contact();
        assert_eq!((q.normal[2], q.point[2]), (-1.0, cs[0].point_on_object.z));
    }

    #[test]
    fn big_plate_on_small_cube_uses_cube_corners_and_far_is_empty() {
        let obj = cube_obj(0.02);
        let link = SharedShape::cuboid(0.05, 0.05, 0.002);
        let g = 4e-5;
        let cs = contacts(
            &obj,
            &Isometry::identity(),
            &link,
            &at(0.0, 0.0, 0.01 + 0.002 + g),
            CONTACT_THRESHOLD_M,
        )
        .unwrap();
        assert!(cs.len() >= 4, "{cs:?}");
        for c in &cs {
            assert!(
                (c.normal_into_object.into_inner() - -Vector::z()).norm() < 1e-6,
                "{c:?}"
            );
        }
        let far = contacts(
            &obj,
            &Isometry::identity(),
            &link,
            &at(0.0, 0.0, 0.05),
            CONTACT_THRESHOLD_M,
        )
        .unwrap();
        assert!(far.is_empty());
    }

    #[test]
    fn capsule_lying_on_face_gives_points_along_it() {
        let obj = cube_obj(0.1);
        let cap = SharedShape::capsule_x(0.02, 0.004);
        let cs = contacts(
            &obj,
            &Isometry::identity(),
            &cap,
            &at(0.0, 0.0, 0.05 + 0.004 + 3e-5),
            CONTACT_THRESHOLD_M,
        )
        .unwrap();
        assert!(cs.len() >= 3, "{cs:?}");
        for c in &cs {
            assert!((c.normal_into_object.into_inner() - -Vector::z()).norm() < 1e-9);
            assert!((c.gap_m - 3e-5).abs() < 1e-9);
        }
    }

    #[test]
    fn penetration_depths() {
        let obj = cube_obj(0.1);
        let link = SharedShape::cuboid(0.01, 0.01, 0.01);
        let id = Isometry::identity();
        assert_eq!(
            penetration_depth(&obj, &id, &link, &at(0.0, 0.0, 0.1)).unwrap(),
            0.0
        );
        let d = penetration_depth(&obj, &id, &link, &at(0.0, 0.0, 0.059)).unwrap();
        assert!((d - 0.001).abs() < 1e-9, "{d}");
        let d = penetration_depth(&obj, &id, &link, &at(0.0, 0.0, 0.0)).unwrap();
        assert!((d - 0.04).abs() < 1e-9, "{d}"); // enclosed: corners 0.04 from the faces
        let ball = SharedShape::ball(0.01);
        let d = penetration_depth(&obj, &id, &ball, &at(0.0, 0.0, 0.057)).unwrap();
        assert!((d - 0.003).abs() < 1e-9, "{d}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let obj = cube_obj(0.1);
        let link = SharedShape::cuboid(0.01, 0.01, 0.01);
        let o = opts();
        let p = at(0.0, 0.0, 0.2);
        let id = Isometry::identity();
        let e = cast_translation(&obj, &id, &link, &p, &Vector::zeros(), 1.0, &o).unwrap_err();
        assert!(
            matches!(e, CollisionError::InvalidInput(ref m) if m.contains("dir")),
            "{e}"
        );
        assert!(cast_translation(&obj, &id, &link, &p, &-Vector::z(), -1.0, &o).is_err());
        assert!(cast_translation(&obj, &id, &link, &p, &-Vector::z(), f64::NAN, &o).is_err());
        assert!(cast_translation(
            &obj,
            &id,
            &link,
            &at(f64::NAN, 0.0, 0.0),
            &-Vector::z(),
            1.0,
            &o
        )
        .is_err());
        let bad_opts = CollisionOptions {
            gap_tolerance_m: 0.0,
            ..o
        };
        assert!(cast_translation(&obj, &id, &link, &p, &-Vector::z(), 1.0, &bad_opts).is_err());
        let cyl = SharedShape::cylinder(0.01, 0.01);
        let e = cast_translation(&obj, &id, &cyl, &p, &-Vector::z(), 1.0, &o).unwrap_err();
        assert!(
            matches!(e, CollisionError::UnsupportedShape(ref m) if m.contains("Cylinder")),
            "{e}"
        );
        let flat = SharedShape::cuboid(0.01, 0.0, 0.01);
        assert!(matches!(
            contacts(&obj, &id, &flat, &p, 1e-4),
            Err(CollisionError::UnsupportedShape(_))
        ));
        assert!(cast_rotation(
            &obj,
            &id,
            &link,
            &p,
            &Point::origin(),
            &Vector::zeros(),
            1.0,
            &o
        )
        .is_err());
        assert!(cast_rotation(
            &obj,
            &id,
            &link,
            &p,
            &Point::origin(),
            &Vector::z(),
            f64::INFINITY,
            &o
        )
        .is_err());
        assert!(contacts(&obj, &id, &link, &p, -1.0).is_err());
        assert!(penetration_depth(&obj, &id, &cyl, &p).is_err());
    }

    /// Timing of one cast against a ~10k-triangle sphere (prints only; run with --release).
    #[test]
    fn timing_casts_against_icosphere() {
        use std::time::Instant;
        let (reps, levels) = if cfg!(debug_assertions) {
            (1, &[3u32][..])
        } else {
            (200, &[4u32, 5][..])
        };
        // ~30-vertex convex hull: points on an ellipsoid (finger-link sized).
        let pts: Vec<Point<Real>> = (0..30)
            .map(|i| {
                let (u, v) = ((i as f64 + 0.5) / 30.0, (i as f64 * 0.618_034).fract());
                let (th, ph) = ((1.0 - 2.0 * u).acos(), 2.0 * PI * v);
                Point::new(
                    0.025 * th.sin() * ph.cos(),
                    0.008 * th.sin() * ph.sin(),
                    0.006 * th.cos(),
                )
            })
            .collect();
        let hull = SharedShape::convex_hull(&pts).unwrap();
        let n_hull = hull.as_convex_polyhedron().unwrap().points().len();
        for &level in levels {
            let (v, t) = icosphere([0.0; 3], 0.05, level);
            let t0 = Instant::now();
            let obj = GraspObject::new(v, t).unwrap();
            let build = t0.elapsed();
            let o = opts();
            let start = at(0.0, 0.0, 0.09);
            let t0 = Instant::now();
            let mut hit = None;
            for _ in 0..reps {
                hit = cast_translation(
                    &obj,
                    &Isometry::identity(),
                    &hull,
                    &start,
                    &-Vector::z(),
                    1.0,
                    &o,
                )
                .unwrap();
            }
            let tr = t0.elapsed() / reps;
            let tr_hit = hit.unwrap();
            // A link swinging about an axis 3 cm off its centre, hitting the sphere face-on...
            let pivot = Point::new(-0.03, 0.0, 0.09);
            let t0 = Instant::now();
            for _ in 0..reps {
                hit = cast_rotation(
                    &obj,
                    &Isometry::identity(),
                    &hull,
                    &start,
                    &pivot,
                    &Vector::y(),
                    2.5,
                    &o,
                )
                .unwrap();
            }
            let rot = t0.elapsed() / reps;
            let rot_hit = hit.unwrap();
            // ...and at a glancing angle (tangent approach: slow convergence of the advancement).
            // Swinging on a 0.446 m arc from a pivot 0.5 m above the centre, dipping 2 mm into it.
            let (arm, a0) = (0.5 - 0.05 - 0.006 + 0.002, 0.2f64);
            let glance = at(-arm * a0.sin(), 0.0, 0.5 - arm * a0.cos());
            let pivot_g = Point::new(0.0, 0.0, 0.5);
            let t0 = Instant::now();
            for _ in 0..reps {
                hit = cast_rotation(
                    &obj,
                    &Isometry::identity(),
                    &hull,
                    &glance,
                    &pivot_g,
                    &-Vector::y(),
                    1.0,
                    &o,
                )
                .unwrap();
            }
            let rot_g = t0.elapsed() / reps;
            let g_hit = hit;
            let t0 = Instant::now();
            let mut n = 0;
            for _ in 0..reps {
                let pose = at(0.0, 0.0, 0.09 - tr_hit.travel);
                n = contacts(
                    &obj,
                    &Isometry::identity(),
                    &hull,
                    &pose,
                    CONTACT_THRESHOLD_M,
                )
                .unwrap()
                .len();
            }
            let ct = t0.elapsed() / reps;
            eprintln!(
                "[timing] icosphere L{level} ({} tris, build {build:?}), {n_hull}-vertex hull: \
                 translation {tr:?} ({} it), rotation face-on {rot:?} ({} it), rotation glancing {rot_g:?} ({:?} it), contacts {ct:?} ({n} pts)",
                obj.triangles().len(),
                tr_hit.iterations,
                rot_hit.iterations,
                g_hit.map(|h| h.iterations),
            );
        }
    }
}
