//! Time and settle statistics of 5-object scenes on the built-in objects (one per category).
//! `cargo run --release --example settle_probe -- [SCENES]`
use dexfarm::assets::object_db::{prepare_all, ObjectDbSettings};
use dexfarm::scene::build::{build_scene, DropObject, Pool};
use dexfarm::scene::spec::SceneSpec;
fn main() {
    let n: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    let objs = prepare_all(&ObjectDbSettings { per_category: 1, ..Default::default() }, None, &|| {}).objects;
    let drops: Vec<DropObject> = objs.iter().map(|o| DropObject::new(o)).collect();
    let spec = SceneSpec::default();
    let pool = Pool::new(&drops, &spec).expect("pool");
    let t = std::time::Instant::now();
    let (mut caps, mut steps, mut replaced) = (0, 0, 0);
    for i in 0..n {
        let s = build_scene(&pool, &spec, 7, i).expect("scene");
        caps += s.stats.hit_cap;
        steps += s.stats.steps;
        replaced += s.stats.replaced;
    }
    let dt = t.elapsed().as_secs_f64();
    println!("{n} scenes: {:.1} ms/scene ({:.1} scenes/s on one core), {:.0} steps/scene, {caps} drops hit the cap, {replaced} replaced", dt * 1e3 / n as f64, n as f64 / dt, steps as f64 / n as f64);
}
