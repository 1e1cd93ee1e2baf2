//! The build's identity (issue #32): a sha256 over the sources that decide what the farm writes
//! (`src/`, the built-in `hands/`, `Cargo.toml` and `Cargo.lock`, which pins rapier, parry and
//! every other crate), exported as `DEXFARM_BUILD_ID` = `VERSION+SOURCEHASH` and recorded in
//! every run's settings, so a unit made by another build is refused on resume and merge.
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let mut list = Vec::new();
    for d in ["src", "hands"] {
        files(&root.join(d), &mut list);
        println!("cargo:rerun-if-changed={d}");
    }
    for f in ["Cargo.toml", "Cargo.lock"] {
        list.push(root.join(f));
        println!("cargo:rerun-if-changed={f}");
    }
    list.sort();
    let mut h = Sha256::new();
    for p in &list {
        let rel = p
            .strip_prefix(&root)
            .unwrap_or(p)
            .to_string_lossy()
            .replace('\\', "/");
        let bytes = std::fs::read(p).unwrap_or_default();
        h.update(rel.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    let hex: String = h.finalize().iter().take(6).map(|b| format!("{b:02x}")).collect();
    println!(
        "cargo:rustc-env=DEXFARM_BUILD_ID={}+{hex}",
        std::env::var("CARGO_PKG_VERSION").unwrap_or_default()
    );
}
