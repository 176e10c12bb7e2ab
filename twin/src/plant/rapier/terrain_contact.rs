//! Exact sphere-on-heightfield contact for Rapier's narrow phase.
//!
//! Parry's generic path for a ball on a heightfield builds one contact manifold per triangle
//! under the ball's bounding box (about 50 on the bundled 10 m, 128x128 `uneven` field), each
//! with its own convex-ball query and internal-edge correction, and Rapier then clusters them
//! again for the solver. For a sphere the contact set has a closed form: the local minima of
//! the distance from the centre to the piecewise-planar surface. [`SphereTerrainDispatcher`]
//! computes exactly those and hands Rapier one manifold per distinct contact (one on smooth
//! ground, two or three in a valley), falling back to Rapier's default dispatcher for every
//! other pair and query.
//!
//! - A triangle's closest point to the centre lying inside its face is always a contact.
//! - One lying on an edge or vertex is a contact only if no other triangle holding that
//!   point is strictly closer: that removes the "ghost" edge contacts that
//!   `FIX_INTERNAL_EDGES` exists to correct, with no tolerance to tune. Coincident points
//!   (the same edge seen from both triangles) are merged.
//! - Warm-start impulses follow a contact from one step to the next by nearest point, so a
//!   contact that crosses into the next triangle keeps its impulse.
//!
//! On an all-zero heightfield this gives the half-space contact exactly (normal +z, depth
//! `z - r`); `tests/rapier_twin.rs` checks the trajectory against flat ground to 1e-6 m and
//! `tests/terrain_contact.rs` checks the contacts against parry's own closest-point query.

use std::cell::RefCell;

use rapier3d_f64::parry::math::{Pose, Real, Vector};
use rapier3d_f64::parry::query::{
    ClosestPoints, Contact, ContactManifold, ContactManifoldsWorkspace, NonlinearRigidMotion,
    PersistentQueryDispatcher, PointQuery, PointQueryWithLocation, QueryDispatcher, ShapeCastHit,
    ShapeCastOptions, ShapeDistance, ShapeIntersection, TrackedContact, Unsupported,
    details::NormalConstraints,
};
use rapier3d_f64::parry::shape::{
    HeightField, PackedFeatureId, Shape, Triangle, TrianglePointLocation,
};

/// A candidate contact: the contact, its distance from the centre, whether the closest point
/// is inside the face, and the triangle.
type Candidate = (SphereContact, Real, bool, Triangle);

thread_local! {
    /// [`sphere_heightfield_contacts`]' candidates, kept from one call to the next so that a
    /// step allocates nothing once it has grown (the narrow phase may run on several threads:
    /// one list per thread).
    static CANDIDATES: RefCell<Vec<Candidate>> = const { RefCell::new(Vec::new()) };
    /// [`sphere_heightfield_manifolds`]' lists, kept the same way.
    static MANIFOLD_SCRATCH: RefCell<ManifoldScratch> = RefCell::new(ManifoldScratch::default());
}

/// The working lists of [`sphere_heightfield_manifolds`]: the contacts, and the matching of
/// this step's contacts to the last step's manifolds, done on indices so that the manifolds
/// themselves are moved within Rapier's own list.
#[derive(Default)]
struct ManifoldScratch {
    contacts: Vec<SphereContact>,
    /// The last step's manifolds' surface points, by their index in `manifolds`.
    old_points: Vec<Option<Vector>>,
    /// The last step's manifolds not matched yet, in the order `Vec::swap_remove` leaves them.
    pool: Vec<usize>,
    /// For each contact, the last step's manifold it continues, if any.
    matched: Vec<Option<usize>>,
    /// Where each manifold in `manifolds` goes (`usize::MAX`: dropped).
    target: Vec<usize>,
}

/// Two contact points closer than this are one contact, m.
const MERGE_DISTANCE_M: Real = 1e-6;
/// A contact of this step inherits the warm-start impulse of the nearest contact of the last
/// step within this distance, m (the contact point moves `|v| dt`, 5 mm at 5 m/s and 1 ms).
const WARMSTART_MATCH_DISTANCE_M: Real = 0.02;

/// One contact between a sphere and a heightfield, in the heightfield's local frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereContact {
    /// The triangle (parry's triangle id) the contact point lies on.
    pub triangle: u32,
    /// The contact point on the surface.
    pub point: Vector,
    /// Unit normal from the surface towards the sphere's centre.
    pub normal: Vector,
    /// Signed distance between the two surfaces (negative: penetrating), m.
    pub dist: Real,
}

/// The contacts of a sphere (centre in the heightfield's local frame) within `prediction` of
/// the surface: the local minima of the centre-to-surface distance, deepest first.
pub fn sphere_heightfield_contacts(
    heightfield: &HeightField,
    centre: Vector,
    radius: Real,
    prediction: Real,
    out: &mut Vec<SphereContact>,
) {
    out.clear();
    let reach = radius + prediction;
    CANDIDATES.with_borrow_mut(|candidates| {
        candidates.clear();
        collect_contacts(heightfield, centre, radius, reach, candidates, out);
    });
}

/// [`sphere_heightfield_contacts`] with its candidate list given.
fn collect_contacts(
    heightfield: &HeightField,
    centre: Vector,
    radius: Real,
    reach: Real,
    candidates: &mut Vec<Candidate>,
    out: &mut Vec<SphereContact>,
) {
    let mut visit = |id: u32, tri: &Triangle| {
        let (proj, location) = tri.project_local_point_and_get_location(centre, false);
        let offset = centre - proj.point;
        let d = offset.length();
        if d > reach {
            return;
        }
        // A heightfield is a graph over its x-z plane: its faces' normals point up (+y).
        let face_normal = tri.normal().map(|n| if n.y < 0.0 { -n } else { n });
        let (normal, dist) = match face_normal {
            // The centre at or below the face's plane (a deep penetration): push out along
            // the face normal.
            Some(n) if offset.dot(n) <= 0.0 || d == 0.0 => (n, offset.dot(n) - radius),
            _ if d > 0.0 => (offset / d, d - radius),
            _ => return,
        };
        let on_face = matches!(location, TrianglePointLocation::OnFace(..));
        candidates.push((
            SphereContact {
                triangle: id,
                point: proj.point,
                normal,
                dist,
            },
            d,
            on_face,
            *tri,
        ));
    };
    for_each_cell_near(heightfield, centre, reach, |i, j| {
        let (left, right) = heightfield.triangles_at(i, j);
        let left_id = (j * heightfield.nrows() + i) as u32;
        let half = (heightfield.nrows() * heightfield.ncols()) as u32;
        if let Some(t) = left {
            visit(left_id, &t);
        }
        if let Some(t) = right {
            visit(left_id + half, &t);
        }
    });
    candidates.sort_by(|a, b| a.1.total_cmp(&b.1));
    for (k, (c, d, on_face, _)) in candidates.iter().enumerate() {
        if !on_face {
            // An edge or vertex point is a local minimum only if no triangle holding it is
            // closer. Only earlier (closer or equal) candidates can be.
            let beaten = candidates[..k].iter().any(|(_, d_other, _, tri)| {
                *d_other < *d && tri.distance_to_local_point(c.point, true) < MERGE_DISTANCE_M
            });
            if beaten {
                continue;
            }
        }
        if out
            .iter()
            .all(|kept| (kept.point - c.point).length() >= MERGE_DISTANCE_M)
        {
            out.push(*c);
        }
    }
}

/// Calls `f(i, j)` for each cell (row i along local z, column j along x) that may hold a point
/// within `reach` of `centre`: those whose x-z rectangle and highest corner pass a lower bound
/// on the distance (the horizontal gap and the height above the top corner). On flat ground
/// only cells within `sqrt(2 r prediction)` of the foot pass; the rest of the bounding box
/// never builds a triangle.
fn for_each_cell_near(
    heightfield: &HeightField,
    centre: Vector,
    reach: Real,
    mut f: impl FnMut(usize, usize),
) {
    let (rows, cols) = (heightfield.nrows(), heightfield.ncols());
    let scale = heightfield.scale();
    let heights = heightfield.heights();
    // Cell index range of the interval [lo, hi] along an axis of `cells` cells of `width`.
    let range = |lo: Real, hi: Real, extent: Real, cells: usize| {
        let width = extent / cells as Real;
        let first = ((lo + 0.5 * extent) / width).floor().max(0.0) as usize;
        let last = (((hi + 0.5 * extent) / width).ceil().max(0.0) as usize).min(cells);
        first..last
    };
    let gap = |lo: Real, hi: Real, x: Real| (lo - x).max(x - hi).max(0.0);
    for j in range(centre.x - reach, centre.x + reach, scale.x, cols) {
        let gx = gap(heightfield.x_at(j), heightfield.x_at(j + 1), centre.x);
        for i in range(centre.z - reach, centre.z + reach, scale.z, rows) {
            let corners = [
                heights[(i, j)],
                heights[(i + 1, j)],
                heights[(i, j + 1)],
                heights[(i + 1, j + 1)],
            ];
            let top = corners.iter().fold(Real::MIN, |m, h| m.max(*h)) * scale.y;
            let above = centre.y - top;
            if above > 0.0 {
                let gz = gap(heightfield.z_at(i), heightfield.z_at(i + 1), centre.z);
                if gx * gx + gz * gz + above * above > reach * reach {
                    continue;
                }
            }
            f(i, j);
        }
    }
}

/// Rapier's default query dispatcher with [`sphere_heightfield_contacts`] for ball-heightfield
/// pairs. Use it as `SphereTerrainDispatcher.chain(DefaultQueryDispatcher)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct SphereTerrainDispatcher;

impl QueryDispatcher for SphereTerrainDispatcher {
    fn intersection_test(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
    ) -> Result<ShapeIntersection, Unsupported> {
        Err(Unsupported)
    }

    fn distance(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
    ) -> Result<ShapeDistance, Unsupported> {
        Err(Unsupported)
    }

    fn contact(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Real,
    ) -> Result<Option<Contact>, Unsupported> {
        Err(Unsupported)
    }

    fn closest_points(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Real,
    ) -> Result<ClosestPoints, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes(
        &self,
        _: &Pose,
        _: Vector,
        _: &dyn Shape,
        _: &dyn Shape,
        _: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }

    fn cast_shapes_nonlinear(
        &self,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: &NonlinearRigidMotion,
        _: &dyn Shape,
        _: Real,
        _: Real,
        _: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        Err(Unsupported)
    }
}

impl<ManifoldData, ContactData> PersistentQueryDispatcher<ManifoldData, ContactData>
    for SphereTerrainDispatcher
where
    ManifoldData: Default + Clone,
    ContactData: Default + Copy,
{
    fn contact_manifolds(
        &self,
        pos12: &Pose,
        g1: &dyn Shape,
        g2: &dyn Shape,
        prediction: Real,
        manifolds: &mut Vec<ContactManifold<ManifoldData, ContactData>>,
        _workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        if let (Some(hf), Some(ball)) = (g1.as_heightfield(), g2.as_ball()) {
            sphere_heightfield_manifolds(hf, ball.radius, pos12, prediction, manifolds, false);
            Ok(())
        } else if let (Some(ball), Some(hf)) = (g1.as_ball(), g2.as_heightfield()) {
            let heightfield_from_ball = pos12.inverse();
            sphere_heightfield_manifolds(
                hf,
                ball.radius,
                &heightfield_from_ball,
                prediction,
                manifolds,
                true,
            );
            Ok(())
        } else {
            Err(Unsupported)
        }
    }

    fn contact_manifold_convex_convex(
        &self,
        _: &Pose,
        _: &dyn Shape,
        _: &dyn Shape,
        _: Option<&dyn NormalConstraints>,
        _: Option<&dyn NormalConstraints>,
        _: Real,
        _: &mut ContactManifold<ManifoldData, ContactData>,
    ) -> Result<(), Unsupported> {
        Err(Unsupported)
    }
}

/// Replaces `manifolds` with one single-point manifold per contact. `flipped`: the ball is
/// the pair's first shape.
fn sphere_heightfield_manifolds<ManifoldData, ContactData>(
    heightfield: &HeightField,
    radius: Real,
    heightfield_from_ball: &Pose,
    prediction: Real,
    manifolds: &mut Vec<ContactManifold<ManifoldData, ContactData>>,
    flipped: bool,
) where
    ManifoldData: Default + Clone,
    ContactData: Default + Copy,
{
    MANIFOLD_SCRATCH.with_borrow_mut(|scratch| {
        rebuild_manifolds(
            heightfield,
            radius,
            heightfield_from_ball,
            prediction,
            manifolds,
            flipped,
            scratch,
        )
    });
}

/// [`sphere_heightfield_manifolds`] with its working lists given.
///
/// Each contact continues the nearest of the last step's manifolds (within
/// [`WARMSTART_MATCH_DISTANCE_M`]) that no earlier contact took: its allocation and its
/// warm-start impulse. The matching runs on indices, with the pool of unmatched manifolds in
/// the order `Vec::swap_remove` would leave a separate list of them (ties go to the same
/// manifold as with such a list); then the manifolds are moved into the contacts' order
/// within `manifolds` itself, so that a step allocates nothing once the lists have grown.
fn rebuild_manifolds<ManifoldData, ContactData>(
    heightfield: &HeightField,
    radius: Real,
    heightfield_from_ball: &Pose,
    prediction: Real,
    manifolds: &mut Vec<ContactManifold<ManifoldData, ContactData>>,
    flipped: bool,
    scratch: &mut ManifoldScratch,
) where
    ManifoldData: Default + Clone,
    ContactData: Default + Copy,
{
    let ManifoldScratch {
        contacts,
        old_points,
        pool,
        matched,
        target,
    } = scratch;
    sphere_heightfield_contacts(
        heightfield,
        heightfield_from_ball.translation,
        radius,
        prediction,
        contacts,
    );
    old_points.clear();
    old_points.extend(manifolds.iter().map(|m| {
        m.points
            .first()
            .map(|p| if flipped { p.local_p2 } else { p.local_p1 })
    }));
    pool.clear();
    pool.extend(0..manifolds.len());
    matched.clear();
    for c in contacts.iter() {
        let nearest = pool
            .iter()
            .enumerate()
            .filter_map(|(k, &i)| old_points[i].map(|p| (k, (p - c.point).length())))
            .filter(|(_, d)| *d < WARMSTART_MATCH_DISTANCE_M)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k);
        matched.push(nearest.map(|k| pool.swap_remove(k)));
    }

    // Where each manifold goes: a matched one to its contact's place, a new one (pushed at the
    // end) where no manifold matched, an unmatched one nowhere (the truncation drops it).
    target.clear();
    target.resize(manifolds.len(), usize::MAX);
    for (k, m) in matched.iter().enumerate() {
        match *m {
            Some(i) => target[i] = k,
            None => {
                manifolds.push(ContactManifold::new());
                target.push(k);
            }
        }
    }
    // Each into its place, following the permutation's cycles.
    for p in 0..manifolds.len() {
        while target[p] != usize::MAX && target[p] != p {
            let q = target[p];
            manifolds.swap(p, q);
            target.swap(p, q);
        }
    }
    manifolds.truncate(contacts.len());

    for ((c, manifold), m) in contacts
        .iter()
        .zip(manifolds.iter_mut())
        .zip(matched.iter())
    {
        let normal_in_ball = heightfield_from_ball.rotation.inverse() * -c.normal;
        let data = match m {
            Some(_) => {
                let data = manifold.points.first().map(|p| p.data).unwrap_or_default();
                manifold.points.clear();
                data
            }
            None => ContactData::default(),
        };
        let mut point = TrackedContact::flipped(
            c.point,
            normal_in_ball * radius,
            PackedFeatureId::face(c.triangle),
            PackedFeatureId::face(0),
            c.dist,
            flipped,
        );
        point.data = data;
        manifold.points.push(point);
        if flipped {
            manifold.local_n1 = normal_in_ball;
            manifold.local_n2 = c.normal;
            manifold.subshape1 = 0;
            manifold.subshape2 = c.triangle;
        } else {
            manifold.local_n1 = c.normal;
            manifold.local_n2 = normal_in_ball;
            manifold.subshape1 = c.triangle;
            manifold.subshape2 = 0;
        }
        manifold.subshape_poses = None;
    }
}
