//! Building a cluttered scene: objects dropped one at a time onto a table with rapier.
//!
//! Scene frame: the table top is the plane z = 0, the table centre is the origin, z is up.
//! For each object slot: draw an object (category weights, then uniformly within the category),
//! draw a pose above the table (uniform rotation, uniform x/y in the spawn rectangle, lowest
//! point `drop_height_m` above the table or above the pile if the low poses collide), reject it
//! when its convex parts intersect an object already there (parry), then step the world until
//! every object has been slower than the settle thresholds for `quiet_steps` steps (or rapier
//! put it to sleep), at most `max_steps`. An object that falls off the table, or the new object
//! when the cap is hit, is removed and a new object is drawn. At the end the pile settles once
//! more, then the **rest check** runs: the poses loaded into a fresh world (no velocities, no
//! contact history, as a reader of the dataset starts) and simulated `settle.rest_s` (1 s)
//! without the damping of `physics`, every body awake; a pile in which an instance moves more than `rest_max_drift_m`
//! (2 mm) or turns more than `rest_max_drift_rad` (2°) is settled again and checked again, up to
//! `rest_retries` times (so is one in which two instances, or one and the table, interpenetrate
//! more than `rest_max_penetration_m`, 1 mm); then the whole pile is drawn again from a new
//! stream, up to `spawn.respawns` (3) times, and after that the scene fails
//! ([`SceneError::NotAtRest`], which the farm records in `failures.jsonl`). The poses at the start of the passing check are the final
//! poses (`scene_from_object`); the drift, the re-settles and the deepest inter-instance and
//! table penetrations there (parry, convex parts) go into [`SettleStats`]. Dynamics use each
//! object's convex decomposition. All draws come from `stream(seed, Stage::Scene, scene_index)`
//! (a respawn `k` from `stream(seed, Stage::Scene, scene_index ^ (k << 40))`).
//!
//! (Over 600 lines: the drop-settling and its rest check work on one rapier world and the body
//! handles of one scene.)

use rapier3d_f64::parry::bounding_volume::BoundingVolume;
use rapier3d_f64::parry::shape::SharedShape;
use rapier3d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

use super::spec::SceneSpec;
use crate::assets::object_db::PreparedObject;
use crate::math::Portable as _;
use crate::math::{Pose, UnitQuaternion, from_parry_pose, to_glam, to_parry_pose};
use crate::rng::{RngExt, Stage, StreamRng, stream};

/// One object instance in a scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Instance {
    /// Index of the object in the pool the scene was built from.
    pub object: usize,
    /// Object id (database name).
    pub object_id: String,
    /// Final pose: object frame → scene frame.
    pub scene_from_object: Pose,
}

/// What settling took.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SettleStats {
    /// Physics steps in total.
    pub steps: u32,
    /// Steps of the final settle.
    pub final_steps: u32,
    /// Drops that ended settled before the step cap.
    pub settled_early: u32,
    /// Drops that hit the step cap.
    pub hit_cap: u32,
    /// Objects removed (fell off or never settled) and replaced.
    pub replaced: u32,
    /// Spawn poses rejected for colliding with the pile.
    pub rejected_poses: u32,
    /// Largest linear speed at the end, m/s.
    pub final_max_speed_m_s: f64,
    /// The last rest check: the largest displacement of any instance during it, m …
    pub rest_drift_m: f64,
    /// … and the largest rotation, rad.
    pub rest_drift_rad: f64,
    /// Rest checks that failed and sent the pile back to settling.
    pub rest_resettles: u32,
    /// Piles drawn before this one that never came to rest (`spawn.respawns`).
    pub respawns: u32,
    /// Deepest penetration between two instances at the recorded poses (their convex parts,
    /// parry), m.
    pub rest_penetration_m: f64,
    /// Deepest penetration of an instance into the table at the recorded poses, m.
    pub rest_table_penetration_m: f64,
}

/// A settled scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Scene index in the run.
    pub index: u64,
    /// Object instances (instance id = position + 1; 0 is the table).
    pub instances: Vec<Instance>,
    /// Settle statistics.
    pub stats: SettleStats,
}

/// Why a scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// No object matches the spec's categories or ids.
    #[error("no object in the database matches objects.categories / objects.ids")]
    EmptyPool,
    /// Too few distinct objects for a scene without repeats.
    #[error("objects.allow_repeats = false but only {have} objects match and a scene needs {need}")]
    TooFewObjects {
        /// matching objects
        have: usize,
        /// objects per scene
        need: usize,
    },
    /// Replacements exhausted.
    #[error("gave up after {0} replaced objects (they kept falling off or never settled)")]
    TooManyReplacements(u32),
    /// The pile kept moving in the rest check.
    #[error(
        "settle.rest_*: the pile is not at rest in any of {draws} draws (spawn.respawns + 1), each after {tries} rest checks (in the last an instance moved {drift_m} m and turned {drift_rad} rad; deepest penetration {penetration_m} m)"
    )]
    NotAtRest {
        /// piles drawn
        draws: u32,
        /// rest checks run
        tries: u32,
        /// largest displacement in the last, m
        drift_m: f64,
        /// largest rotation in the last, rad
        drift_rad: f64,
        /// deepest penetration (between instances or into the table) at the start of the last, m
        penetration_m: f64,
    },
}

/// An object ready for the drop: its compound of convex parts and a few facts.
pub struct DropObject {
    /// Compound of the convex parts, object frame.
    pub shape: SharedShape,
    /// The convex parts one by one, object frame.
    pub parts: Vec<SharedShape>,
    /// Mesh vertices, object frame (for the lowest point after rotation).
    pub vertices: Vec<crate::math::P3>,
    /// Category (for the weights).
    pub category: String,
    /// Object id.
    pub id: String,
    /// The compound's mass properties at the density first asked for
    /// ([`Self::mass_properties`]).
    mass: std::sync::OnceLock<(f64, rp::MassProperties)>,
}

impl DropObject {
    /// The compound's mass properties at `density_kg_m3` (object frame), computed once: every
    /// drop, respawn, rest-check and lift world inserts the same object again, and rapier would
    /// compute them from the parts each time. The same numbers as rapier's own
    /// (`ColliderMassProps::Density` calls the same `Shape::mass_properties`).
    pub fn mass_properties(&self, density_kg_m3: f64) -> rp::MassProperties {
        let &(d, mp) = self
            .mass
            .get_or_init(|| (density_kg_m3, self.shape.mass_properties(density_kg_m3)));
        if d == density_kg_m3 {
            mp
        } else {
            self.shape.mass_properties(density_kg_m3)
        }
    }

    /// Build from a prepared object (the compound of its convex parts).
    pub fn new(obj: &PreparedObject) -> Self {
        let hull =
            |pts: &[crate::math::P3]| SharedShape::convex_hull(&pts.iter().map(to_glam).collect::<Vec<_>>());
        let mut parts: Vec<SharedShape> = obj
            .convex_parts
            .iter()
            .filter_map(|p| hull(&p.vertices))
            .collect();
        if parts.is_empty() {
            // no usable parts: the hull of the mesh
            parts.push(
                hull(&obj.mesh.vertices).unwrap_or_else(|| SharedShape::ball(obj.aabb.diagonal() / 2.0)),
            );
        }
        let shape = SharedShape::compound(parts.iter().map(|p| (rp::Pose::IDENTITY, p.clone())).collect());
        Self {
            shape,
            parts,
            vertices: obj.mesh.vertices.clone(),
            category: obj.entry.category.clone(),
            id: obj.entry.name.clone(),
            mass: std::sync::OnceLock::new(),
        }
    }
}

/// The pool of objects a scene draws from, filtered and weighted by the spec.
pub struct Pool<'a> {
    objects: &'a [DropObject],
    /// (object indices, weight) per category, in sorted category order.
    groups: Vec<(Vec<usize>, f64)>,
}

impl<'a> Pool<'a> {
    /// Filter `objects` by the spec's ids or categories and weights.
    pub fn new(objects: &'a [DropObject], spec: &SceneSpec) -> Result<Self, SceneError> {
        let o = &spec.objects;
        let mut by_cat = std::collections::BTreeMap::<&str, Vec<usize>>::new();
        for (i, d) in objects.iter().enumerate() {
            let keep = if !o.ids.is_empty() {
                o.ids.contains(&d.id)
            } else {
                o.categories.is_empty() || o.categories.contains(&d.category)
            };
            if keep {
                by_cat.entry(d.category.as_str()).or_default().push(i);
            }
        }
        let groups: Vec<(Vec<usize>, f64)> = by_cat
            .into_iter()
            .map(|(c, v)| (v, o.weights.get(c).copied().unwrap_or(1.0)))
            .filter(|(_, w)| *w > 0.0)
            .collect();
        if groups.is_empty() {
            return Err(SceneError::EmptyPool);
        }
        let have: usize = groups.iter().map(|g| g.0.len()).sum();
        if !o.allow_repeats && have < o.count_max as usize {
            return Err(SceneError::TooFewObjects {
                have,
                need: o.count_max as usize,
            });
        }
        Ok(Self { objects, groups })
    }

    fn draw(&self, rng: &mut StreamRng, taken: &[usize], allow_repeats: bool) -> usize {
        loop {
            let total: f64 = self.groups.iter().map(|g| g.1).sum();
            let mut u = rng.random::<f64>() * total;
            let mut g = &self.groups[self.groups.len() - 1];
            for grp in &self.groups {
                if u < grp.1 {
                    g = grp;
                    break;
                }
                u -= grp.1;
            }
            let i = g.0[rng.random_range(0..g.0.len())];
            if allow_repeats || !taken.contains(&i) {
                return i;
            }
        }
    }
}

fn uniform_rotation(rng: &mut StreamRng) -> UnitQuaternion<f64> {
    // Shoemake's method
    let (u1, u2, u3) = (rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let t = std::f64::consts::TAU;
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        b * (t * u3).cos_p(),
        a * (t * u2).sin_p(),
        a * (t * u2).cos_p(),
        b * (t * u3).sin_p(),
    ))
}

struct Body {
    object: usize,
    handle: rp::RigidBodyHandle,
}

fn pose_of(world: &rp::PhysicsWorld, h: rp::RigidBodyHandle) -> Pose {
    from_parry_pose(world.bodies[h].position())
}

fn fell_off(world: &rp::PhysicsWorld, b: &Body, spec: &SceneSpec) -> bool {
    let p = world.bodies[b.handle].position().translation;
    let [sx, sy] = spec.table.size_m;
    p.z < -0.02 || p.x.abs() > sx / 2.0 || p.y.abs() > sy / 2.0 || !p.z.is_finite()
}

/// Step until settled or the cap; removes fallen bodies as it goes. Returns (steps, settled).
fn settle(
    world: &mut rp::PhysicsWorld,
    bodies: &mut Vec<Body>,
    spec: &SceneSpec,
    removed: &mut Vec<usize>,
) -> (u32, bool) {
    let s = &spec.settle;
    let mut quiet = 0;
    for step in 1..=s.max_steps {
        world.step();
        let mut k = 0;
        while k < bodies.len() {
            if fell_off(world, &bodies[k], spec) {
                let b = bodies.remove(k);
                world.remove_body_with_colliders(b.handle, true);
                removed.push(b.object);
            } else {
                k += 1;
            }
        }
        let calm = bodies.iter().all(|b| {
            let rb = &world.bodies[b.handle];
            rb.is_sleeping()
                || (rb.linvel().length() < s.linear_speed_m_s && rb.angvel().length() < s.angular_speed_rad_s)
        });
        quiet = if calm { quiet + 1 } else { 0 };
        if quiet >= s.quiet_steps {
            return (step, true);
        }
    }
    (s.max_steps, false)
}

/// Build scene `index` from the pool: drop, settle, record (see the module docs). A pile that
/// fails the rest check is drawn again from scratch, up to `spawn.respawns` times: draw `k` (0
/// first) comes from `stream(seed, Stage::Scene, index ^ (k << 40))`, so the scene stays a
/// function of the seed and its index.
pub fn build_scene(pool: &Pool, spec: &SceneSpec, seed: u64, index: u64) -> Result<Scene, SceneError> {
    let mut draw = 0u32;
    loop {
        match build_pile(
            pool,
            spec,
            stream(seed, Stage::Scene, index ^ (u64::from(draw) << 40)),
            index,
        ) {
            Ok(mut scene) => {
                scene.stats.respawns = draw;
                return Ok(scene);
            }
            Err(SceneError::NotAtRest { .. }) if draw < spec.spawn.respawns => draw += 1,
            Err(SceneError::NotAtRest {
                tries,
                drift_m,
                drift_rad,
                penetration_m,
                ..
            }) => {
                return Err(SceneError::NotAtRest {
                    draws: draw + 1,
                    tries,
                    drift_m,
                    drift_rad,
                    penetration_m,
                });
            }
            Err(e) => return Err(e),
        }
    }
}

/// One draw of scene `index` from `rng`.
fn build_pile(pool: &Pool, spec: &SceneSpec, mut rng: StreamRng, index: u64) -> Result<Scene, SceneError> {
    let o = &spec.objects;
    let count = if o.count_max > o.count_min {
        rng.random_range(o.count_min..=o.count_max)
    } else {
        o.count_min
    } as usize;
    let ph = &spec.physics;
    let mut world = table_world(spec);
    let mut bodies: Vec<Body> = Vec::new();
    let mut stats = SettleStats::default();
    let mut removed = Vec::new();
    while bodies.len() < count {
        if stats.replaced > spec.spawn.max_replacements {
            return Err(SceneError::TooManyReplacements(stats.replaced));
        }
        let taken: Vec<usize> = bodies.iter().map(|b| b.object).collect();
        let i = pool.draw(&mut rng, &taken, o.allow_repeats);
        let d = &pool.objects[i];
        // pile top (highest point of what is there)
        let pile_top = bodies
            .iter()
            .map(|b| {
                let pose = to_parry_pose(&pose_of(&world, b.handle));
                pool.objects[b.object].shape.compute_aabb(&pose).maxs.z
            })
            .fold(0.0f64, f64::max);
        let mut placed = None;
        for attempt in 0..spec.spawn.max_tries {
            let rot = uniform_rotation(&mut rng);
            let x = (rng.random::<f64>() * 2.0 - 1.0) * spec.spawn.half_extent_m[0];
            let y = (rng.random::<f64>() * 2.0 - 1.0) * spec.spawn.half_extent_m[1];
            let h = spec.spawn.drop_height_m[0]
                + rng.random::<f64>() * (spec.spawn.drop_height_m[1] - spec.spawn.drop_height_m[0]);
            let low = d
                .vertices
                .iter()
                .map(|v| (rot * v.coords).z)
                .fold(f64::INFINITY, f64::min);
            // the first half of the tries drops from just above the table, the rest above the pile
            let base = if attempt < spec.spawn.max_tries / 2 {
                0.0
            } else {
                pile_top
            };
            let pose = Pose::from_parts(nalgebra::Translation3::new(x, y, base + h - low), rot);
            let pp = to_parry_pose(&pose);
            let hits = bodies.iter().any(|b| {
                let other = to_parry_pose(&pose_of(&world, b.handle));
                rapier3d_f64::parry::query::intersection_test(
                    &pp,
                    d.shape.as_ref(),
                    &other,
                    pool.objects[b.object].shape.as_ref(),
                )
                .map(|r| r.intersecting)
                .unwrap_or(true)
            });
            if hits {
                stats.rejected_poses += 1;
                continue;
            }
            placed = Some(pose);
            break;
        }
        let Some(pose) = placed else {
            stats.replaced += 1;
            continue;
        };
        let rb = insert_instance(&mut world, d, &pose, spec, true);
        bodies.push(Body {
            object: i,
            handle: rb,
        });
        removed.clear();
        let (steps, ok) = settle(&mut world, &mut bodies, spec, &mut removed);
        stats.steps += steps;
        if ok {
            stats.settled_early += 1;
        } else {
            stats.hit_cap += 1;
            // the new object never settled: take it out (if it is still there)
            if let Some(k) = bodies.iter().position(|b| b.handle == rb) {
                let b = bodies.remove(k);
                world.remove_body_with_colliders(b.handle, true);
                removed.push(b.object);
            }
        }
        stats.replaced += removed.len() as u32;
    }
    // final settle, then the rest check (settled again after each failed one)
    let s = &spec.settle;
    let poses = loop {
        removed.clear();
        let (steps, _) = settle(&mut world, &mut bodies, spec, &mut removed);
        stats.final_steps = steps;
        stats.steps += steps;
        stats.replaced += removed.len() as u32;
        stats.final_max_speed_m_s = bodies
            .iter()
            .map(|b| world.bodies[b.handle].linvel().length())
            .fold(0.0, f64::max);
        let (poses, d, r, steps, mut fresh, handles) = rest_check(&world, pool, &bodies, spec);
        stats.steps += steps;
        (stats.rest_drift_m, stats.rest_drift_rad) = (d, r);
        (stats.rest_penetration_m, stats.rest_table_penetration_m) = rest_penetrations(pool, &bodies, &poses);
        let pen = stats.rest_penetration_m.max(stats.rest_table_penetration_m);
        if d <= s.rest_max_drift_m && r <= s.rest_max_drift_rad && pen <= s.rest_max_penetration_m {
            break poses;
        }
        if stats.rest_resettles >= s.rest_retries {
            return Err(SceneError::NotAtRest {
                draws: 1,
                tries: stats.rest_resettles + 1,
                drift_m: d,
                drift_rad: r,
                penetration_m: pen,
            });
        }
        stats.rest_resettles += 1;
        // settle on from where the check left the pile, with the damping back on
        for (b, h) in bodies.iter_mut().zip(handles) {
            let rb = &mut fresh.bodies[h];
            rb.set_linear_damping(ph.linear_damping);
            rb.set_angular_damping(ph.angular_damping);
            b.handle = h;
        }
        world = fresh;
    };
    // an object lost in the final settle leaves the scene one short; that is recorded, not hidden
    let instances: Vec<Instance> = bodies
        .iter()
        .zip(poses)
        .map(|(b, p)| Instance {
            object: b.object,
            object_id: pool.objects[b.object].id.clone(),
            scene_from_object: p,
        })
        .collect();
    Ok(Scene {
        index,
        instances,
        stats,
    })
}

/// At the given poses: the deepest penetration between two instances and the deepest of an
/// instance into the table, m (0 when none).
fn rest_penetrations(pool: &Pool, bodies: &[Body], poses: &[Pose]) -> (f64, f64) {
    let (mut between, mut table) = (0.0f64, 0.0f64);
    for (i, (a, pa)) in bodies.iter().zip(poses).enumerate() {
        let da = &pool.objects[a.object];
        // each part's box is exact in z (a convex part's lowest vertex); the compound's is not
        let qa = to_parry_pose(pa);
        let low = da
            .parts
            .iter()
            .map(|p| p.compute_aabb(&qa).mins.z)
            .fold(f64::INFINITY, f64::min);
        table = table.max(-low);
        for (b, pb) in bodies[i + 1..].iter().zip(&poses[i + 1..]) {
            between = between.max(pair_penetration(da, pa, &pool.objects[b.object], pb));
        }
    }
    (between, table)
}

/// The scene's physics world with the table in it (top face at z = 0) and nothing else.
fn table_world(spec: &SceneSpec) -> rp::PhysicsWorld {
    let ph = &spec.physics;
    let mut world = rp::PhysicsWorld {
        gravity: rp::Vector::new(0.0, 0.0, -ph.gravity_m_s2),
        ..Default::default()
    };
    world.integration_parameters.dt = ph.dt_s;
    // rapier reuses contacts of pairs that moved less than 5 cm (× length unit) since their last
    // update: far too coarse for household objects, which then rock for ever on stale contacts
    world.integration_parameters.contact_recycling = false;
    // clustering merges the manifolds of a compound's parts into one; with our multi-part
    // objects it injected energy (a screwdriver rolled for 400 steps); per-part manifolds settle
    world.integration_parameters.contact_clustering = false;
    // stiffer contacts than rapier's 30 Hz, or the pile sinks into itself (see PhysicsSpec)
    world.integration_parameters.contact_softness.natural_frequency = ph.contact_stiffness_hz;
    if !ph.ccd {
        world.integration_parameters.max_ccd_substeps = 0;
    }
    let [sx, sy] = spec.table.size_m;
    let table = world.insert_body(rp::RigidBodyBuilder::fixed().translation(rp::Vector::new(
        0.0,
        0.0,
        -spec.table.thickness_m / 2.0,
    )));
    world.insert_collider(
        rp::ColliderBuilder::cuboid(sx / 2.0, sy / 2.0, spec.table.thickness_m / 2.0)
            .friction(ph.friction)
            .restitution(ph.restitution),
        Some(table),
    );
    world
}

/// Add an instance as a dynamic body at `scene_from_object`, with the damping of `physics`
/// (`damped`) or none and never asleep (the rest check).
fn insert_instance(
    world: &mut rp::PhysicsWorld,
    d: &DropObject,
    scene_from_object: &Pose,
    spec: &SceneSpec,
    damped: bool,
) -> rp::RigidBodyHandle {
    let ph = &spec.physics;
    let b = rp::RigidBodyBuilder::dynamic().pose(to_parry_pose(scene_from_object));
    let b = if damped {
        b.linear_damping(ph.linear_damping)
            .angular_damping(ph.angular_damping)
    } else {
        b.can_sleep(false)
    };
    let rb = world.insert_body(b);
    world.insert_collider(
        rp::ColliderBuilder::new(d.shape.clone())
            .mass_properties(d.mass_properties(ph.density_kg_m3))
            .friction(ph.friction)
            .restitution(ph.restitution),
        Some(rb),
    );
    rb
}

/// The rest check: the current poses loaded into a fresh world (no velocities, no contact
/// history: as anyone who reads the poses back starts) and simulated for `settle.rest_s`
/// without the damping of `physics`, every body awake. Returns the poses at the start, the
/// largest displacement (m) and rotation (rad) of any body from them over every step, the steps
/// run, and the fresh world with its bodies (in `bodies`' order) where a failed check settles on.
fn rest_check(
    world: &rp::PhysicsWorld,
    pool: &Pool,
    bodies: &[Body],
    spec: &SceneSpec,
) -> (
    Vec<Pose>,
    f64,
    f64,
    u32,
    rp::PhysicsWorld,
    Vec<rp::RigidBodyHandle>,
) {
    let steps = (spec.settle.rest_s / spec.physics.dt_s).round() as u32;
    let start: Vec<Pose> = bodies.iter().map(|b| pose_of(world, b.handle)).collect();
    let mut fresh = table_world(spec);
    let handles: Vec<rp::RigidBodyHandle> = bodies
        .iter()
        .zip(&start)
        .map(|(b, p)| insert_instance(&mut fresh, &pool.objects[b.object], p, spec, false))
        .collect();
    let (mut d, mut r) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        fresh.step();
        for (h, p0) in handles.iter().zip(&start) {
            let p = pose_of(&fresh, *h);
            d = d.max((p.translation.vector - p0.translation.vector).norm());
            r = r.max(p0.rotation.angle_to(&p.rotation));
        }
    }
    (start, d, r, steps, fresh, handles)
}

/// Lowest point of an instance above the table (m; negative = below the table top).
pub fn lowest_point_z(d: &DropObject, scene_from_object: &Pose) -> f64 {
    d.vertices
        .iter()
        .map(|v| (scene_from_object * v).z)
        .fold(f64::INFINITY, f64::min)
}

/// How instance `b` touches instance `a`: over the contacts of their convex parts closer than
/// `margin_m`, the largest upward (scene +z) component of the contact normal pointing from `a`
/// to `b` (1: `b` rests right on top of `a`; 0: side by side; −1: `a` rests on `b`); `None`
/// when they are further apart.
pub fn contact_up(a: &DropObject, pa: &Pose, b: &DropObject, pb: &Pose, margin_m: f64) -> Option<f64> {
    let (qa, qb) = (to_parry_pose(pa), to_parry_pose(pb));
    if !a
        .shape
        .compute_aabb(&qa)
        .loosened(margin_m)
        .intersects(&b.shape.compute_aabb(&qb))
    {
        return None;
    }
    let mut up: Option<f64> = None;
    for sa in &a.parts {
        let xa = sa.compute_aabb(&qa).loosened(margin_m);
        for sb in &b.parts {
            if !xa.intersects(&sb.compute_aabb(&qb)) {
                continue;
            }
            if let Ok(Some(c)) =
                rapier3d_f64::parry::query::contact(&qa, sa.as_ref(), &qb, sb.as_ref(), margin_m)
            {
                up = Some(up.map_or(c.normal1.z, |u| u.max(c.normal1.z)));
            }
        }
    }
    up
}

/// Deepest penetration between two instances' convex parts (m, 0 when apart).
pub fn pair_penetration(a: &DropObject, pa: &Pose, b: &DropObject, pb: &Pose) -> f64 {
    let (qa, qb) = (to_parry_pose(pa), to_parry_pose(pb));
    if !a.shape.compute_aabb(&qa).intersects(&b.shape.compute_aabb(&qb)) {
        return 0.0;
    }
    let boxes = |d: &DropObject, q| d.parts.iter().map(|s| s.compute_aabb(q)).collect::<Vec<_>>();
    let (ba, bb) = (boxes(a, &qa), boxes(b, &qb));
    let mut deepest = 0.0f64;
    for (sa, xa) in a.parts.iter().zip(&ba) {
        for (sb, xb) in b.parts.iter().zip(&bb) {
            if !xa.intersects(xb) {
                continue;
            }
            if let Ok(Some(c)) = rapier3d_f64::parry::query::contact(&qa, sa.as_ref(), &qb, sb.as_ref(), 0.0)
            {
                deepest = deepest.max(-c.dist);
            }
        }
    }
    deepest
}
