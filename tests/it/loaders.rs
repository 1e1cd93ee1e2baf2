//! File formats and folder layouts of user meshes, broken meshes reported (not fatal), and the
//! real YCB meshes of `../shared/refdata`.
use std::path::Path;

use dexfarm::assets::object_db::{Layout, MeshUnits, ObjectDbSettings, ObjectSource, discover, prepare_all};
use dexfarm::geometry::mesh::{Mesh, Part};
use dexfarm::geometry::primitives::box_mesh;
use dexfarm::math::{V3, pose_from_xyz_rpy};

fn cube(edge: f64) -> Mesh {
    box_mesh(V3::new(edge, edge * 0.8, edge * 1.2), Part::Unknown)
}

fn write_stl_binary(m: &Mesh, p: &Path) {
    let tris: Vec<stl_io::Triangle> = (0..m.triangles.len())
        .map(|t| {
            let c = m.corners(t);
            let n = m.area_vector(t).normalize();
            stl_io::Triangle {
                normal: stl_io::Normal::new([n.x as f32, n.y as f32, n.z as f32]),
                vertices: c.map(|v| stl_io::Vertex::new([v.x as f32, v.y as f32, v.z as f32])),
            }
        })
        .collect();
    let mut f = std::fs::File::create(p).expect("stl");
    stl_io::write_stl(&mut f, tris.iter()).expect("write stl");
}

fn write_stl_ascii(m: &Mesh, p: &Path) {
    let mut s = String::from("solid t\n");
    for t in 0..m.triangles.len() {
        let n = m.area_vector(t).normalize();
        s += &format!("facet normal {} {} {}\nouter loop\n", n.x, n.y, n.z);
        for v in m.corners(t) {
            s += &format!("vertex {} {} {}\n", v.x, v.y, v.z);
        }
        s += "endloop\nendfacet\n";
    }
    s += "endsolid t\n";
    std::fs::write(p, s).expect("ascii stl");
}

fn write_ply(m: &Mesh, p: &Path, binary: bool) {
    let fmt = if binary { "binary_little_endian" } else { "ascii" };
    let header = format!(
        "ply\nformat {fmt} 1.0\ncomment dexfarm test\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        m.vertices.len(),
        m.triangles.len()
    );
    let mut bytes = header.into_bytes();
    if binary {
        for v in &m.vertices {
            for c in [v.x, v.y, v.z] {
                bytes.extend((c as f32).to_le_bytes());
            }
        }
        for t in &m.triangles {
            bytes.push(3);
            for i in t {
                bytes.extend((*i as i32).to_le_bytes());
            }
        }
    } else {
        let mut s = String::new();
        for v in &m.vertices {
            s += &format!("{} {} {}\n", v.x, v.y, v.z);
        }
        for t in &m.triangles {
            s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
        }
        bytes.extend(s.into_bytes());
    }
    std::fs::write(p, bytes).expect("ply");
}

fn user_only(dir: &Path) -> ObjectDbSettings {
    ObjectDbSettings {
        builtin: false,
        user_dirs: vec![dir.to_path_buf()],
        ..Default::default()
    }
}

#[test]
fn every_supported_file_and_layout_loads() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    let m = cube(0.06);
    m.write_obj(&d.join("a_obj.obj")).expect("obj");
    write_stl_binary(&m, &d.join("b_stl_bin.stl"));
    write_stl_ascii(&m, &d.join("c_stl_ascii.STL"));
    write_ply(&m, &d.join("d_ply_ascii.ply"), false);
    write_ply(&m, &d.join("e_ply_bin.ply"), true);
    // URDF with visual + collision meshes, the visual offset by a joint
    std::fs::create_dir_all(d.join("meshes")).expect("dir");
    m.write_obj(&d.join("meshes/vis.obj")).expect("obj");
    std::fs::write(
        d.join("f_urdf.urdf"),
        r#"<robot name="o"><link name="base"><visual><origin xyz="0.1 0 0"/><geometry><mesh filename="package://o/meshes/vis.obj"/></geometry></visual>
           <collision><origin xyz="0.1 0 0"/><geometry><mesh filename="meshes/vis.obj"/></geometry></collision></link></robot>"#,
    )
    .expect("urdf");
    // YCB: google_16k, poisson, and a per-object folder with a collision decomposition
    for (name, sub) in [("g_ycb16k", "google_16k"), ("h_ycbpoisson", "poisson")] {
        std::fs::create_dir_all(d.join(name).join(sub)).expect("dir");
        m.write_obj(&d.join(name).join(sub).join("textured.obj"))
            .expect("obj");
    }
    std::fs::create_dir_all(d.join("i_ycbflat")).expect("dir");
    m.write_obj(&d.join("i_ycbflat/textured_simple.obj"))
        .expect("obj");
    let mut two = cube(0.03);
    let mut other = cube(0.03);
    other.transform(&pose_from_xyz_rpy([0.0, 0.0, 0.04], [0.0; 3]));
    two.append(&other);
    two.write_obj(&d.join("i_ycbflat/collision_vhacd.obj"))
        .expect("obj");
    // DexGraspNet: meshdata/CODE/coacd/decomposed.obj (two convex pieces)
    std::fs::create_dir_all(d.join("meshdata/core-mug-1234/coacd")).expect("dir");
    two.write_obj(&d.join("meshdata/core-mug-1234/coacd/decomposed.obj"))
        .expect("obj");
    std::fs::write(d.join("notes.md"), "not a mesh").expect("md");

    let settings = user_only(d);
    let (entries, fails) = discover(&settings);
    assert!(fails.is_empty(), "{fails:?}");
    let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "a_obj",
            "b_stl_bin",
            "c_stl_ascii",
            "d_ply_ascii",
            "e_ply_bin",
            "f_urdf",
            "g_ycb16k",
            "h_ycbpoisson",
            "i_ycbflat",
            "core-mug-1234"
        ]
    );
    let layout = |n: &str| match &entries.iter().find(|e| e.name == n).expect("entry").source {
        ObjectSource::File { layout, .. } => *layout,
        ObjectSource::Procedural(_) => Layout::Procedural,
    };
    assert_eq!(layout("f_urdf"), Layout::Urdf);
    assert_eq!(layout("g_ycb16k"), Layout::Ycb);
    assert_eq!(layout("core-mug-1234"), Layout::DexGraspNet);
    let set = prepare_all(&settings, None, &|| {});
    assert!(set.failures.is_empty(), "{:?}", set.failures);
    assert_eq!(set.objects.len(), 10);
    for o in &set.objects {
        let ext = o.aabb.extents();
        let want = if o.entry.name == "core-mug-1234" {
            V3::new(0.03, 0.024, 0.076)
        } else {
            V3::new(0.06, 0.048, 0.072)
        };
        assert!((ext - want).norm() < 1e-6, "{}: extents {ext:?}", o.entry.name);
        assert!(o.watertight, "{}", o.entry.name);
        assert_eq!(o.cloud.points.len(), 2048);
    }
    let parts = |n: &str| {
        set.objects
            .iter()
            .find(|o| o.entry.name == n)
            .expect("obj")
            .convex_parts
            .len()
    };
    assert_eq!(
        parts("i_ycbflat"),
        2,
        "collision_vhacd.obj pieces are the convex parts"
    );
    assert_eq!(parts("core-mug-1234"), 2, "CoACD pieces are the convex parts");
    assert_eq!(parts("f_urdf"), 1);
    // URDF visual offset is in the source frame; the object frame is re-centred
    let u = set
        .objects
        .iter()
        .find(|o| o.entry.name == "f_urdf")
        .expect("urdf");
    assert!((u.object_from_source.translation.vector.x + 0.1).abs() < 1e-9);
}

#[test]
fn units_and_scale_choices_make_one_object_per_scale() {
    let tmp = tempfile::tempdir().expect("tmp");
    cube(6.0).write_obj(&tmp.path().join("cm_box.obj")).expect("obj");
    let settings = ObjectDbSettings {
        mesh_units: MeshUnits::Cm,
        scales: vec![1.0, 2.0],
        ..user_only(tmp.path())
    };
    let set = prepare_all(&settings, None, &|| {});
    let names: Vec<&str> = set.objects.iter().map(|o| o.entry.name.as_str()).collect();
    assert_eq!(names, ["cm_box@1", "cm_box@2"]);
    assert!((set.objects[0].aabb.extents().x - 0.06).abs() < 1e-9);
    assert!((set.objects[1].aabb.extents().x - 0.12).abs() < 1e-9);
}

#[test]
fn broken_meshes_are_reported_with_file_and_reason_and_the_rest_is_prepared() {
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    cube(0.05).write_obj(&d.join("good.obj")).expect("obj");
    std::fs::write(d.join("garbage.obj"), "this is not an obj file\nv 1 2\nf 9 9 9\n").expect("w");
    std::fs::write(d.join("nan.obj"), "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n").expect("w");
    std::fs::write(d.join("empty.stl"), b"").expect("w");
    std::fs::write(d.join("flat.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n0.1 0 0\n0.2 0 0\n3 0 1 2\n").expect("w");
    cube(5.0).write_obj(&d.join("huge.obj")).expect("obj");
    std::fs::create_dir_all(d.join("stray_folder")).expect("dir");
    std::fs::write(d.join("stray_folder/readme.txt"), "x").expect("w");
    let set = prepare_all(&user_only(d), None, &|| {});
    let names: Vec<&str> = set.objects.iter().map(|o| o.entry.name.as_str()).collect();
    assert_eq!(names, ["good"]);
    let reason = |item: &str| {
        set.failures
            .iter()
            .find(|f| f.item.contains(item))
            .map(|f| f.reason.clone())
            .unwrap_or_else(|| panic!("no failure for {item}: {:?}", set.failures))
    };
    for (item, words) in [
        ("garbage", vec!["garbage.obj"]),
        ("nan", vec!["non-finite", "nan.obj"]),
        ("empty", vec!["empty.stl"]),
        ("flat", vec!["degenerate", "flat.ply"]),
        ("huge", vec!["absurdly large", "huge.obj"]),
        (
            "stray_folder",
            vec!["no recognised object layout", "stray_folder"],
        ),
    ] {
        let r = reason(item);
        for w in words {
            assert!(r.contains(w), "{item}: {r:?} lacks {w:?}");
        }
    }
}

#[test]
fn real_ycb_meshes_load_with_their_vhacd_parts() {
    let Some(ycb) = crate::util::refdata("objects/ycb") else {
        return;
    };
    let settings = user_only(&ycb);
    let set = prepare_all(&settings, None, &|| {});
    assert!(set.failures.is_empty(), "{:?}", set.failures);
    let want = [
        ("002_master_chef_can", 1),
        ("003_cracker_box", 1),
        ("005_tomato_soup_can", 1),
        ("006_mustard_bottle", 4),
        ("009_gelatin_box", 1),
        ("010_potted_meat_can", 1),
        ("011_banana", 6),
        ("035_power_drill", 9),
        ("037_scissors", 14),
        ("061_foam_brick", 1),
    ];
    assert_eq!(set.objects.len(), want.len());
    for (o, (name, parts)) in set.objects.iter().zip(want) {
        assert_eq!(o.entry.name, name);
        assert_eq!(
            o.convex_parts.len(),
            parts,
            "{name}: parts of collision_vhacd.obj"
        );
        assert_eq!(o.cloud.points.len(), 2048);
        let big = o.aabb.extents().max();
        assert!(big > 0.05 && big < 0.25, "{name}: {big} m");
        assert!(o.mass.mass_kg > 0.0);
    }
}

/// Issue #32: the loaders never panic on damaged input. 10,400 mutations (seeded: byte flips,
/// deleted, duplicated and inserted runs, random bytes, truncation, digits changed) of valid
/// OBJ, ASCII and binary STL, ASCII and binary PLY, and URDF + sidecar files, each loaded as the
/// farm loads it (for meshes: load, then `validate`, weld and validate again, as `prepare`
/// does). Every case must return, Ok or an error naming the file; none may panic. The time of the
/// whole sweep bounds a hang.
#[test]
fn issue_32_mutated_meshes_and_urdfs_never_panic_the_loaders() {
    use dexfarm::assets::loaders::load_mesh_file;
    use dexfarm::rng::{RngExt, Stage, stream};
    let tmp = tempfile::tempdir().expect("tmp");
    let d = tmp.path();
    let m = cube(0.05);
    let (obj, stl_a, stl_b, ply_a, ply_b) = (
        d.join("v.obj"),
        d.join("va.stl"),
        d.join("vb.stl"),
        d.join("va.ply"),
        d.join("vb.ply"),
    );
    m.write_obj(&obj).expect("obj");
    write_stl_ascii(&m, &stl_a);
    write_stl_binary(&m, &stl_b);
    write_ply(&m, &ply_a, false);
    write_ply(&m, &ply_b, true);
    let urdf =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("hands/leap/leap.urdf")).expect("leap urdf");
    let sidecar = std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("hands/leap/leap.toml"))
        .expect("leap sidecar");
    let mutate = |src: &[u8], rng: &mut dexfarm::rng::StreamRng| -> Vec<u8> {
        let mut b = src.to_vec();
        for _ in 0..rng.random_range(1..=4u32) {
            if b.is_empty() {
                b.push(b'0');
            }
            let at = rng.random_range(0..b.len());
            let len = rng.random_range(1..=64usize).min(b.len() - at);
            match rng.random_range(0..7u32) {
                0 => b[at] ^= 1 << rng.random_range(0..8u32),
                1 => drop(b.drain(at..at + len)),
                2 => {
                    let run: Vec<u8> = b[at..at + len].to_vec();
                    b.splice(at..at, run);
                }
                3 => {
                    let junk: Vec<u8> = (0..len).map(|_| rng.random::<u8>()).collect();
                    b.splice(at..at, junk);
                }
                4 => b.truncate(at),
                5 => b[at] = b"0123456789-.eE+nN "[rng.random_range(0..18usize)],
                _ => b[at] = rng.random::<u8>(),
            }
        }
        b
    };
    let limits = dexfarm::assets::object_db::ObjectDbSettings::default().size_limits;
    let files = [
        (&obj, "obj"),
        (&stl_a, "stl"),
        (&stl_b, "stl"),
        (&ply_a, "ply"),
        (&ply_b, "ply"),
    ];
    let originals: Vec<Vec<u8>> = files
        .iter()
        .map(|(p, _)| std::fs::read(p).expect("read"))
        .collect();
    let (mut ok, mut refused) = (0usize, 0usize);
    let t = std::time::Instant::now();
    for case in 0..10_400u64 {
        let mut rng = stream(32, Stage::Learn, case);
        let k = (case % 6) as usize;
        let outcome = if k < 5 {
            let p = d.join(format!("m.{}", files[k].1));
            std::fs::write(&p, mutate(&originals[k], &mut rng)).expect("write");
            std::panic::catch_unwind(|| {
                // `prepare` wraps the mesh checks' errors with the path (`PrepError::Invalid`)
                let at = |e: dexfarm::geometry::mesh::MeshError| format!("{e}: {}", p.display());
                load_mesh_file(&p)
                    .map_err(|e| e.to_string())
                    .and_then(|mut mesh| {
                        mesh.validate(&limits).map_err(at)?;
                        mesh.weld(1e-6);
                        mesh.validate(&limits).map_err(at)
                    })
            })
            .map(|r| r.map_err(|e| (e, p.display().to_string())))
        } else {
            let (u, s) = if rng.random::<bool>() {
                (mutate(&urdf, &mut rng), sidecar.clone())
            } else {
                (urdf.clone(), mutate(&sidecar, &mut rng))
            };
            let (up, sp) = (d.join("h.urdf"), d.join("h.toml"));
            std::panic::catch_unwind(|| {
                dexfarm::hand::HandModel::from_texts(
                    &String::from_utf8_lossy(&s),
                    &sp,
                    &String::from_utf8_lossy(&u),
                    &up,
                )
                .map(|_| ())
                .map_err(|e| e.to_string())
            })
            .map(|r| r.map_err(|e| (e, format!("{} or {}", up.display(), sp.display()))))
        };
        match outcome {
            Err(_) => panic!("case {case} (file kind {k}) panicked"),
            Ok(Ok(())) => ok += 1,
            Ok(Err((e, names))) => {
                refused += 1;
                let named = names.split(" or ").any(|n| e.contains(n))
                    || e.contains("h.urdf")
                    || e.contains("h.toml");
                assert!(
                    named,
                    "case {case}: the error does not name the file ({names}): {e}"
                );
            }
        }
    }
    println!(
        "10,400 mutated files: {ok} loaded, {refused} refused with an error naming the file, none panicked, in {:.1} s",
        t.elapsed().as_secs_f64()
    );
}
