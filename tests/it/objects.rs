//! The built-in object database: closed meshes of sane size with outward normals and part
//! labels, deterministic canonical clouds, preparation cache, thread-count independence.
use dexfarm::assets::object_db::{ObjectDbSettings, PrepCache, discover, prepare, prepare_all};
use dexfarm::assets::procedural::{CATEGORIES, Category, Recipe, build};
use dexfarm::geometry::mesh::Part;
use dexfarm::math::to_glam;
use parry3d_f64::query::PointQuery;

/// Size range (bounding-box largest edge, m) each category must respect.
fn size_range(c: Category) -> (f64, f64) {
    match c {
        Category::Box => (0.04, 0.16),
        Category::Can => (0.05, 0.14),
        Category::Bottle => (0.15, 0.26),
        Category::Mug => (0.07, 0.13),
        Category::Bowl => (0.12, 0.18),
        Category::Cup => (0.08, 0.12),
        Category::Plate => (0.18, 0.26),
        // semi-axes to 5 cm, stretched up to 1.25× in z, plus the stem (the seed sweep found 0.134)
        Category::Fruit => (0.05, 0.14),
        Category::Banana => (0.12, 0.22),
        Category::Hammer => (0.20, 0.31),
        // body diameter from 16 cm plus a handle from 12 cm, less their overlap (the sweep: 0.278)
        Category::Pan => (0.27, 0.43),
        Category::SprayBottle => (0.15, 0.22),
        Category::Screwdriver => (0.15, 0.26),
    }
}

#[test]
fn every_category_makes_closed_outward_meshes_of_realistic_size() {
    for &c in &CATEGORIES {
        for instance in 0..4 {
            let m = build(&Recipe {
                category: c,
                instance,
                seed: 0,
            });
            let (comp, n) = m.components();
            for k in 0..n as u32 {
                let cm = m.component_mesh(&comp, k);
                let topo = cm.topology();
                assert!(topo.watertight(), "{c:?}#{instance} component {k}: {topo:?}");
                assert!(
                    cm.signed_volume() > 0.0,
                    "{c:?}#{instance} component {k} faces inward"
                );
            }
            let ext = m.aabb().extents();
            let big = ext.max();
            let (lo, hi) = size_range(c);
            assert!(
                big >= lo && big <= hi,
                "{c:?}#{instance}: largest edge {big:.3} m outside [{lo}, {hi}]"
            );
            assert!(
                ext.min() > 0.004,
                "{c:?}#{instance}: thinnest extent {:.4} m",
                ext.min()
            );
            assert!(
                m.aabb().min.z.abs() < 1e-3,
                "{c:?}#{instance} should stand on z = 0"
            );
        }
    }
}

/// Issue #32: every seed gives valid built-in objects. 200 seeds per category (instance 7, the
/// one that failed): the mesh passes the checks `prepare` makes (finite, non-degenerate, within
/// the size limits, before and after welding), its components are closed and outward, and its
/// size is the category's; the full preparation (decomposition, cloud) runs for seed 3, where
/// `pan_007` once had a non-finite vertex, and for a spread of seeds.
#[test]
fn issue_32_every_category_is_valid_for_200_seeds() {
    use dexfarm::assets::object_db::{ObjectEntry, ObjectSource};
    let settings = ObjectDbSettings::default();
    for &c in &CATEGORIES {
        let mut sizes = (f64::INFINITY, 0.0f64);
        for seed in 0..200u64 {
            let recipe = Recipe {
                category: c,
                instance: 7,
                seed,
            };
            let mut m = build(&recipe);
            let at = recipe.describe();
            m.validate(&settings.size_limits)
                .unwrap_or_else(|e| panic!("{at}: {e}"));
            m.weld(settings.weld_tolerance_m);
            m.validate(&settings.size_limits)
                .unwrap_or_else(|e| panic!("{at} after welding: {e}"));
            let (comp, n) = m.components();
            for k in 0..n as u32 {
                let cm = m.component_mesh(&comp, k);
                assert!(cm.topology().watertight(), "{at} component {k} is open");
                assert!(cm.signed_volume() > 0.0, "{at} component {k} faces inward");
            }
            let big = m.aabb().extents().max();
            let (lo, hi) = size_range(c);
            assert!(
                big >= lo && big <= hi,
                "{at}: largest edge {big:.3} m outside [{lo}, {hi}]"
            );
            sizes.0 = sizes.0.min(big);
            sizes.1 = sizes.1.max(big);
            if seed == 3 || seed % 50 == 17 {
                let entry = ObjectEntry {
                    name: format!("{}_007", c.name()),
                    category: c.name().into(),
                    source: ObjectSource::Procedural(recipe.clone()),
                    scale: 1.0,
                };
                let p = prepare(&entry, &settings).unwrap_or_else(|e| panic!("{at}: {e}"));
                assert!(
                    !p.convex_parts.is_empty()
                        && p.mesh
                            .vertices
                            .iter()
                            .all(|v| v.coords.iter().all(|x| x.is_finite())),
                    "{at}"
                );
            }
        }
        println!(
            "{}: largest edge {:.3}–{:.3} m over 200 seeds",
            c.name(),
            sizes.0,
            sizes.1
        );
    }
}

#[test]
fn multi_part_categories_carry_their_part_labels() {
    let want: &[(Category, &[Part])] = &[
        (Category::Mug, &[Part::Body, Part::Handle]),
        (Category::Bottle, &[Part::Body, Part::Neck, Part::Lid]),
        (Category::Can, &[Part::Body, Part::Lid]),
        (Category::Hammer, &[Part::Handle, Part::Head]),
        (Category::Pan, &[Part::Body, Part::Handle]),
        (
            Category::SprayBottle,
            &[Part::Body, Part::Neck, Part::Head, Part::Trigger],
        ),
        (Category::Screwdriver, &[Part::Handle, Part::Shaft]),
        (Category::Fruit, &[Part::Body, Part::Stem]),
        (Category::Banana, &[Part::Body, Part::Stem]),
    ];
    let settings = ObjectDbSettings::default();
    let (entries, _) = discover(&settings);
    for (c, parts) in want {
        let e = entries
            .iter()
            .find(|e| e.category == c.name())
            .expect("category present");
        let o = prepare(e, &settings).expect("prepares");
        for p in *parts {
            assert!(o.cloud.parts.contains(p), "{}: cloud has no {p:?} points", e.name);
        }
        assert!(!o.cloud.parts.contains(&Part::Unknown), "{}", e.name);
    }
}

#[test]
fn canonical_cloud_has_2048_surface_points_with_unit_outward_normals_and_is_deterministic() {
    let settings = ObjectDbSettings::default();
    let (entries, _) = discover(&settings);
    for name in ["mug_000", "box_001", "banana_002", "spray_bottle_000"] {
        let e = entries.iter().find(|e| e.name == name).expect("entry");
        let a = prepare(e, &settings).expect("prepares");
        let b = prepare(e, &settings).expect("prepares again");
        assert_eq!(a, b, "{name}: preparation is deterministic");
        assert_eq!(a.cloud.points.len(), 2048);
        assert!(a.watertight, "{name}");
        // the object is the union of its closed components: one oriented trimesh each
        let (comp, n) = a.mesh.components();
        let tms: Vec<_> = (0..n as u32)
            .map(|k| {
                let cm = a.mesh.component_mesh(&comp, k);
                let verts: Vec<_> = cm.vertices.iter().map(to_glam).collect();
                parry3d_f64::shape::TriMesh::with_flags(
                    verts,
                    cm.triangles.clone(),
                    parry3d_f64::shape::TriMeshFlags::ORIENTED,
                )
                .expect("trimesh")
            })
            .collect();
        let inside = |q: &dexfarm::math::P3| tms.iter().any(|tm| tm.contains_local_point(to_glam(q)));
        for (p, n) in a.cloud.points.iter().zip(&a.cloud.normals) {
            assert!((n.norm() - 1.0).abs() < 1e-9);
            let dists: Vec<f64> = tms
                .iter()
                .map(|tm| crate::util_dist(tm.project_local_point(to_glam(p), false).point, p))
                .collect();
            let d = dists.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(d < 1e-9, "{name}: point off the surface by {d}");
            if dists.iter().filter(|&&x| x < 5e-4).count() > 1 {
                continue; // at a junction of two parts: a step along the normal may enter the other part
            }
            // 0.2 mm along the normal is outside the object, 0.5 mm against it inside (walls are >= 3 mm;
            // a larger outward step can land in a neighbouring part at a concave junction)
            assert!(!inside(&(p + n * 0.0002)), "{name}: normal points inward at {p}");
            assert!(inside(&(p - n * 0.0005)), "{name}: inside test failed at {p}");
        }
        // object frame: bounding-box centre at the origin
        assert!(a.aabb.center().coords.norm() < 1e-9);
        assert!(
            a.mass.mass_kg > 0.0 && a.mass.mass_kg < 3.0,
            "{name}: {} kg",
            a.mass.mass_kg
        );
        assert!(!a.convex_parts.is_empty());
    }
}

#[test]
fn same_seed_same_objects_different_seed_different_objects() {
    let a = build(&Recipe {
        category: Category::Mug,
        instance: 3,
        seed: 7,
    });
    let b = build(&Recipe {
        category: Category::Mug,
        instance: 3,
        seed: 7,
    });
    let c = build(&Recipe {
        category: Category::Mug,
        instance: 3,
        seed: 8,
    });
    let d = build(&Recipe {
        category: Category::Mug,
        instance: 4,
        seed: 7,
    });
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a, d);
}

#[test]
fn default_database_holds_about_100_objects_and_prepares_identically_on_1_and_2_threads_with_cache() {
    let settings = ObjectDbSettings {
        per_category: 2,
        ..Default::default()
    };
    let (entries, fails) = discover(&ObjectDbSettings::default());
    assert_eq!(entries.len(), 104);
    assert!(fails.is_empty());
    let tmp = tempfile::tempdir().expect("tmp");
    let cache = PrepCache::new(tmp.path());
    let run = |threads: usize, cache: Option<&PrepCache>| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
            .install(|| prepare_all(&settings, cache, &|| {}))
    };
    let one = run(1, None);
    let two = run(2, Some(&cache));
    assert_eq!(one.objects.len(), 26);
    assert!(one.failures.is_empty(), "{:?}", one.failures);
    for (a, b) in one.objects.iter().zip(&two.objects) {
        assert_eq!(a.as_ref(), b.as_ref());
    }
    assert_eq!(two.cache_hits, 0);
    let again = run(2, Some(&cache));
    assert_eq!(
        again.cache_hits, 26,
        "second run reads every object from the cache"
    );
    for (a, b) in one.objects.iter().zip(&again.objects) {
        assert_eq!(a.as_ref(), b.as_ref());
    }
}
